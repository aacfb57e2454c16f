"""Per-call cost of capturing reward terms (``compile_reward(..., capture_terms=True)``).

Prints microseconds per call of the same rewards compiled with and without
capture, on the real views of mujoco/hopper-front-flip (its expert reward)
and of the example pendulum (a plain-float reward with several locals), and
the cost of the term-statistics wrapper per evaluation step. No assertions.

    .venv/bin/python benchmarks/term_capture.py
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def per_call(fn, view, action, n: int = 20000) -> float:
    for _ in range(500):
        fn(view, action)
    t = time.perf_counter()
    for _ in range(n):
        fn(view, action)
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    from t2r_core.feedback import TermRecorder
    from t2r_core.plugins import get_registry
    from t2r_core.rewardfn import compile_reward

    reg = get_registry()
    for task in ("mujoco/hopper-front-flip", "pendulum/swing-up"):
        if task not in reg.tasks:
            print(f"{task}: not installed, skipped")
            continue
        spec, ab = reg.task(task)
        code = next(e.code for e in ab.examples() if e.task_id == spec.id)
        env = ab.make_env(spec, seed=0)
        env.reset(seed=0)
        view = ab.view(env)
        action = env.action_space.sample()
        desc = ab.describe(spec)
        off = compile_reward(code, abstraction=desc)
        on = compile_reward(code, abstraction=desc, capture_terms=True)
        t_off = min(per_call(off, view, action) for _ in range(3))
        t_on = min(per_call(on, view, action) for _ in range(3))
        print(f"{task}: {t_off:.2f} us/call plain, {t_on:.2f} us/call with capture "
              f"(+{t_on - t_off:.2f} us), terms: {sorted(on.last_terms or {})}")
        env.close()
    rec = TermRecorder("/tmp/t2r-bench-terms.json")
    terms = {f"t{i}": float(i) for i in range(6)}
    n = 100000
    t = time.perf_counter()
    for _ in range(n):
        rec.add(terms)
    print(f"TermRecorder.add with 6 terms: {(time.perf_counter() - t) / n * 1e6:.2f} us/step")


if __name__ == "__main__":
    main()
