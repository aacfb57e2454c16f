"""Hopper steps/s: reward computed through the view vs the native gymnasium env (same run).

Prints steps/s of

- ``native``: ``gymnasium.make("Hopper-v5")`` with its own reward,
- ``adapter``: the adapter's env (success tracker, kinematics refresh), env reward,
- ``view+reward``: the adapter's env inside the core's RewardWrapper, the shipped
  expert reward of mujoco/hopper-move-forward compiled by
  ``t2r_core.rewardfn.compile_reward`` (sandbox guard on) and read through the view,
- ``view+plain``: the same, the reward exec'd without the guard,
- ``raw+plain``: the same reward hand-written against ``data.qpos``/``data.qvel``
  (no view): ``view+plain / raw+plain`` is the view's own cost,

and the ratio view+reward / native (target >= 0.95). Variants are run
interleaved, several rounds, best round kept, timed in process CPU time, so
background load on a shared machine hits them alike.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/view_overhead.py [--steps 20000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def _steps_per_s(env, actions) -> float:
    env.reset(seed=0)
    t0 = time.process_time()  # CPU time of this process: other jobs on the machine do not count
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return len(actions) / (time.process_time() - t0)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args()

    import gymnasium as gym
    import numpy as np
    from t2r_mujoco.abstraction import MuJoCoLocomotion, expert_code

    from t2r_core.wrapper import RewardWrapper

    ab = MuJoCoLocomotion()
    task = ab._task("hopper-move-forward")
    code = expert_code(task.name)
    try:
        from t2r_core.rewardfn import compile_reward

        reward = compile_reward(code, abstraction=ab.describe(task))
        how = "t2r_core.rewardfn.compile_reward (guarded)"
    except ImportError:  # the core's compiler is not there: plain exec
        ns: dict = {}
        exec(compile(code, "<expert>", "exec"), ns)
        reward = ns["compute_dense_reward"]
        how = "plain exec (t2r_core.rewardfn missing)"

    ns: dict = {}
    exec(compile(code, "<expert>", "exec"), ns)
    plain = ns["compute_dense_reward"]

    def raw_reward(env):
        """The same expert reward read straight from MuJoCo's arrays, no view (the floor for any view)."""
        data = env.unwrapped.data
        qpos, qvel = data.qpos, data.qvel
        from t2r_mujoco.views import hopper_healthy_test

        healthy = hopper_healthy_test(env)

        def fn(_view, action):
            pitch = (qpos[2] + np.pi) % (2 * np.pi) - np.pi
            alive = 1.0 if healthy() else 0.0
            return 2.0 * qvel[0] + alive - 0.5 * pitch**2 - 1e-3 * float(np.dot(action, action))

        return fn

    actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, 3))
    envs = {
        "native": gym.make(task.env_id, max_episode_steps=task.max_episode_steps),
        "adapter": ab.make_env(task),
        "view+reward": RewardWrapper(ab.make_env(task), ab, reward),
        "view+plain": RewardWrapper(ab.make_env(task), ab, plain),
    }
    raw_env = ab.make_env(task)
    envs["raw+plain"] = RewardWrapper(raw_env, ab, raw_reward(raw_env))
    best = {k: 0.0 for k in envs}
    for _ in range(args.rounds):
        for name, env in envs.items():
            best[name] = max(best[name], _steps_per_s(env, actions))

    # the reward call alone, through the view
    env = envs["view+reward"]
    view = env.view
    env.reset(seed=0)
    env.step(actions[0])
    n = 20_000

    def call_us(fn) -> float:
        t0 = time.process_time()
        for i in range(n):
            fn(view, actions[i % len(actions)])
        return (time.process_time() - t0) / n * 1e6

    print(f"reward runtime: {how}")
    for name, sps in best.items():
        print(f"{name:>12s}: {sps:9.0f} steps/s")
    print(f"reward call through the view: {call_us(reward):.1f} us guarded, {call_us(plain):.1f} us plain")
    print(f"ratio view+reward / native: {best['view+reward'] / best['native']:.3f}  (target >= 0.95)")
    print(f"ratio view+plain / native:  {best['view+plain'] / best['native']:.3f}  (the same reward, no sandbox guard)")
    print(f"ratio adapter / native:     {best['adapter'] / best['native']:.3f}  (success tracker only, no reward)")
    print(f"ratio view+plain / raw+plain: {best['view+plain'] / best['raw+plain']:.3f}  (the view vs reading the arrays)")


if __name__ == "__main__":
    main()
