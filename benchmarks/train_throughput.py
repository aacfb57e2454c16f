"""Training throughput: sb3-ppo with a generated reward through the view vs plain SB3 PPO.

Both arms train PPO with the task's hyper-parameters (paper table: 8 envs in a
DummyVecEnv, 2048 steps per update, [256, 256]) for the same number of steps
in this one process, alternating A/B several times so that load from other
processes hits both alike:

- **plain**: ``stable_baselines3.PPO`` on the adapter's env and its native reward;
- **t2r**: the ``sb3-ppo`` trainer on the same env wrapped by
  :class:`t2r_core.wrapper.RewardWrapper` with a reward compiled by
  :func:`t2r_core.rewardfn.compile_reward` (the library/expert reward, read
  through ``abstraction.view(env)``), evaluation and checkpoints off.

It prints steps/s of each arm, their ratio (target >= 0.95), and the per-step
cost of the reward path alone (wrapper + view + sandboxed call). Timings only;
nothing is asserted.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/train_throughput.py [--task T] [--steps N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="mujoco/hopper-move-forward")
    ap.add_argument("--steps", type=int, default=32768, help="steps per arm and repeat")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv
    from t2r_sb3.trainers import SB3Trainer, _split

    from t2r_core.plugins import get_registry
    from t2r_core.protocols import EvalPoint, TrainContext
    from t2r_core.rewardfn import compile_reward
    from t2r_core.wrapper import RewardWrapper

    torch.set_num_threads(1)
    reg = get_registry()
    spec, abstraction = reg.task(args.task)
    code = next(e.code for e in abstraction.examples() if e.task_id == spec.id)
    description = abstraction.describe(spec)
    trainer = SB3Trainer("sb3-ppo")
    hp = trainer.check_hyperparams(spec, {})
    algo_kwargs, policy_kwargs, extras = _split("sb3-ppo", hp)
    n_envs = int(extras.get("n_envs", 1))

    def wrapped_env(seed: int | None = None):
        env = abstraction.make_env(spec, seed=seed)
        return RewardWrapper(env, abstraction, compile_reward(code, abstraction=description))

    def plain() -> tuple[float, float]:
        # timed like the trainer: build the envs and the model, learn, save the policy
        t0, c0 = time.perf_counter(), time.process_time()
        venv = DummyVecEnv([lambda i=i: Monitor(abstraction.make_env(spec, seed=i)) for i in range(n_envs)])
        model = PPO("MlpPolicy", venv, policy_kwargs=policy_kwargs, seed=0, verbose=0, device="cpu", **algo_kwargs)
        model.learn(args.steps)
        with tempfile.TemporaryDirectory() as tmp:
            model.save(Path(tmp) / "policy.zip")
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        venv.close()
        return model.num_timesteps / dt, model.num_timesteps / dc

    def t2r() -> tuple[float, float]:
        with tempfile.TemporaryDirectory() as tmp:
            ctx = TrainContext(
                task=spec, seed=0, total_steps=args.steps, hyperparams=dict(hp), run_dir=Path(tmp),
                make_env=wrapped_env, evaluate=lambda policy, steps: EvalPoint(steps, 0.0, 0.0, 0.0),
                eval_every=0, checkpoint_dir=Path(tmp) / "checkpoints", checkpoint_every=0, log=lambda m: None,
            )
            t0, c0 = time.perf_counter(), time.process_time()
            res = trainer.train(ctx)  # includes building the envs and the model, and saving policy.zip
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
        return res.steps / dt, res.steps / dc

    # the reward path alone: wrapper + view + guarded call, per env step
    env = wrapped_env(0)
    raw = abstraction.make_env(spec, seed=0)
    for e in (env, raw):
        e.reset(seed=0)
    a = env.action_space.sample() * 0.0
    n = 2000

    def loop(e) -> float:
        t0 = time.process_time()
        for _ in range(n):
            _, _, term, trunc, _ = e.step(a)
            if term or trunc:
                e.reset()
        return (time.process_time() - t0) / n * 1e6

    wrapped_us = min(loop(env) for _ in range(5))  # CPU time, best of 5: robust to other processes
    raw_us = min(loop(raw) for _ in range(5))

    print(f"task {spec.id}, sb3-ppo {dict(hp)}")
    print(f"{args.steps} steps per arm, {args.repeats} repeats (alternating), torch threads 1, cpu")
    wall: dict[str, list[float]] = {"plain": [], "t2r": []}
    cpu: dict[str, list[float]] = {"plain": [], "t2r": []}
    for r in range(args.repeats):
        for name, fn in (("plain", plain), ("t2r", t2r)) if r % 2 == 0 else (("t2r", t2r), ("plain", plain)):
            w, c = fn()
            wall[name].append(w)
            cpu[name].append(c)
            print(f"  repeat {r}: {name:5s} {w:8.0f} steps/s wall, {c:8.0f} steps per CPU-second", flush=True)
    p, t = statistics.median(wall["plain"]), statistics.median(wall["t2r"])
    pc, tc = statistics.median(cpu["plain"]), statistics.median(cpu["t2r"])
    print(f"plain SB3 PPO, native reward : {p:8.0f} steps/s wall, {pc:8.0f} steps/CPU-s (medians)")
    print(f"t2r sb3-ppo, generated reward: {t:8.0f} steps/s wall, {tc:8.0f} steps/CPU-s (medians)")
    print(f"ratio t2r / plain            : {t / p:8.3f} wall, {tc / pc:8.3f} CPU  (target >= 0.95; on a shared "
          "machine the CPU ratio is the steadier figure)")
    print(f"env step alone: {raw_us:.1f} us CPU; with RewardWrapper + view + reward: {wrapped_us:.1f} us "
          f"(+{wrapped_us - raw_us:.1f} us per step)")


if __name__ == "__main__":
    main()
