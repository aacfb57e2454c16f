"""Train PPO on a MuJoCo task with its shipped expert reward; print success by the task's criterion.

Evidence for the expert rewards and the thresholds of the success criteria
(not a test). Uses the paper's PPO settings from the task's trainer_defaults
(n_envs 8, 2048 steps per update, batch 64, 10 epochs, lr 3e-4, gamma 0.99,
[256, 256]) with stable-baselines3, one torch thread, DummyVecEnv.

    nice -n 10 .venv/bin/python benchmarks/train_mujoco_expert.py mujoco/hopper-move-forward \
        --steps 160000 --eval-every 40960 --episodes 20
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


def _reward_fn(code: str):
    """Compile reward code with the core's sandboxed compiler if present, else plain exec."""
    try:
        from t2r_core.rewardfn import compile_reward

        return compile_reward(code), "t2r_core.rewardfn.compile_reward"
    except ImportError:
        ns: dict = {}
        exec(compile(code, "<expert>", "exec"), ns)
        return ns["compute_dense_reward"], "exec"


def evaluate(model, ab, task, episodes: int, seed: int = 10_000) -> dict:
    """Deterministic episodes; success = the criterion held at some step."""
    env = ab.make_env(task)
    succ, disp, lengths = 0, [], []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        ok = False
        t = 0
        for t in range(task.max_episode_steps):  # noqa: B007 (t is read after the loop)
            action, _ = model.predict(obs, deterministic=True)
            obs, _r, term, trunc, info = env.step(action)
            ok = ok or ab.success(env, info)
            if term or trunc:
                break
        succ += ok
        lengths.append(t + 1)
        disp.append(info.get("t2r", {}))
    env.close()
    return {"success_rate": succ / episodes, "mean_length": sum(lengths) / len(lengths), "last_metrics": disp[:5]}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("task")
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--eval-every", type=int, default=40_960)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reward", default=None, help="file with reward code (default: the task's expert)")
    p.add_argument("--save", default=None, help="save the final model here")
    args = p.parse_args()

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv
    from t2r_mujoco.abstraction import MuJoCoLocomotion, expert_code

    from t2r_core.wrapper import RewardWrapper

    torch.set_num_threads(1)
    ab = MuJoCoLocomotion()
    task = ab._task(args.task)
    hp = dict(task.trainer_defaults["sb3-ppo"])
    total = args.steps or hp["total_steps"]
    code = open(args.reward).read() if args.reward else expert_code(task.name)
    fn, how = _reward_fn(code)

    def make(i: int):
        def _f():
            return RewardWrapper(ab.make_env(task, seed=args.seed * 100 + i), ab, fn)

        return _f

    venv = DummyVecEnv([make(i) for i in range(hp["n_envs"])])
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=hp["n_steps"],
        batch_size=hp["batch_size"],
        n_epochs=hp["n_epochs"],
        learning_rate=hp["learning_rate"],
        gamma=hp["gamma"],
        policy_kwargs={"net_arch": list(hp["net_arch"])},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    t0 = time.time()
    log = []

    class Eval(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next = args.eval_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next += args.eval_every
                r = evaluate(self.model, ab, task, args.episodes)
                r.update(steps=self.num_timesteps, wall_s=round(time.time() - t0, 1))
                log.append(r)
                print(json.dumps(r), flush=True)
            return True

    model.learn(total_timesteps=total, callback=Eval())
    wall = time.time() - t0
    r = evaluate(model, ab, task, args.episodes)
    r.update(steps=model.num_timesteps, wall_s=round(wall, 1), final=True, reward_runtime=how, task=task.id)
    print(json.dumps(r), flush=True)
    if args.save:
        model.save(args.save)


if __name__ == "__main__":
    main()
