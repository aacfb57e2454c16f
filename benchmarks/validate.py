"""Validation speed and the per-call overhead of the guarded reward.

Prints
- the median time to validate one candidate with a warm sandbox worker
  (env cached) and cold (fresh worker: start, imports, env build, probe);
- the per-call overhead of ``compile_reward``'s guarded callable against the
  same function called natively, and the env-step throughput ratio
  (env.step + reward, guarded vs native; the project targets >= 0.95).

Usage: ``python benchmarks/validate.py [TASK ...]`` (default: pendulum/swing-up and
mujoco/hopper-move-forward when installed). Never asserts anything.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


def _expert(task_id: str) -> str:
    from t2r_core.plugins import get_registry

    _, abst = get_registry().task(task_id)
    for ex in abst.examples():
        if ex.task_id == task_id:
            return ex.code
    raise SystemExit(f"no expert reward for {task_id}")


def bench_validation(task_id: str, cfg, repeats: int = 15, cold_repeats: int = 3) -> None:
    from t2r_core.generation import validate
    from t2r_core.sandbox import shutdown_workers

    code = _expert(task_id)
    cold = []
    for _ in range(cold_repeats):
        shutdown_workers()
        t = time.perf_counter()
        rep = validate(code, task_id, config=cfg)
        cold.append(time.perf_counter() - t)
        assert rep.valid, rep.message
    warm = []
    for _ in range(repeats):
        t = time.perf_counter()
        rep = validate(code, task_id, config=cfg)
        warm.append(time.perf_counter() - t)
    shutdown_workers()
    n = cfg.validation.n_states
    print(
        f"{task_id:32s} validate ({n} states): warm median {statistics.median(warm) * 1000:8.1f} ms   "
        f"cold median {statistics.median(cold):6.2f} s"
    )


def bench_overhead(task_id: str, steps: int = 2000) -> None:
    import numpy as np

    from t2r_core.plugins import get_registry
    from t2r_core.rewardfn import compile_reward

    task, abst = get_registry().task(task_id)
    code = _expert(task_id)
    guarded = compile_reward(code, abstraction=abst.describe(task))
    ns: dict = {}
    exec(compile(code, "<native>", "exec"), ns)  # the same code, unguarded: the baseline
    native = ns["compute_dense_reward"]
    env = abst.make_env(task, seed=0)
    env.reset(seed=0)
    view = abst.view(env)
    action = env.action_space.sample()

    def per_call(f) -> float:
        import timeit

        return min(timeit.repeat(lambda: f(view, action), number=steps, repeat=25)) / steps

    c_native, c_guarded = per_call(native), per_call(guarded)
    actions = [env.action_space.sample() for _ in range(steps)]

    def loop(f) -> float:
        env.reset(seed=0)
        t = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            f(view, a)
            if term or trunc:
                env.reset()
        return steps / (time.perf_counter() - t)

    # alternate the two many times and keep each one's best: the machine is shared, noise only slows down
    rates_n, rates_g = [], []
    for _ in range(7):
        rates_n.append(loop(native))
        rates_g.append(loop(guarded))
    env.close()
    overhead = max(0.0, c_guarded - c_native)
    step_native = 1.0 / max(rates_n)
    print(
        f"{task_id:32s} reward call: native {c_native * 1e6:6.2f} us, guarded {c_guarded * 1e6:6.2f} us "
        f"(+{overhead * 1e6:.2f} us)   step+reward guarded/native: measured {max(rates_g) / max(rates_n):.3f} "
        f"({max(rates_g):,.0f} vs {max(rates_n):,.0f} steps/s), from the overhead "
        f"{step_native / (step_native + overhead):.3f}"
    )
    del np


def bench_pure_overhead() -> None:
    """The wrapper alone: a reward that returns 0.0, guarded vs native (min of many repeats)."""
    import timeit

    from t2r_core.rewardfn import compile_reward

    code = "def compute_dense_reward(self, action):\n    return 0.0\n"
    ns: dict = {}
    exec(code, ns)
    native, guarded = ns["compute_dense_reward"], compile_reward(code)
    t_n = min(timeit.repeat(lambda: native(None, None), number=100000, repeat=15)) / 100000
    t_g = min(timeit.repeat(lambda: guarded(None, None), number=100000, repeat=15)) / 100000
    print(f"guard overhead per reward call (trivial reward): {(t_g - t_n) * 1e6:.2f} us")


def main(argv: list[str]) -> None:
    from t2r_core.config import load_config
    from t2r_core.plugins import get_registry

    reg = get_registry()
    tasks = argv or [
        t for t in ("pendulum/swing-up", "mujoco/hopper-move-forward", "metaworld/drawer-open") if t in reg.tasks
    ]
    cfg = load_config()
    print(
        f"n_states={cfg.validation.n_states}, call_timeout={cfg.validation.call_timeout} s, python {sys.version.split()[0]}"
    )
    for t in tasks:
        bench_validation(t, cfg)
    bench_pure_overhead()
    for t in tasks:
        bench_overhead(t)


if __name__ == "__main__":
    main(sys.argv[1:])
