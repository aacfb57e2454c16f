"""Train SB3 SAC on a MetaWorld task from its shipped expert reward; print the success curve.

Uses the real pieces of text2reward: the adapter's ``make_env`` and view, the
core's reward compiler (``t2r_core.rewardfn.compile_reward``) and
``RewardWrapper``; success is MetaWorld's own ``info["success"]``. SAC uses
the paper's hyper-parameters (the task's ``trainer_defaults["sb3-sac"]``).

    nice -n 10 .venv/bin/python adapters/metaworld/scripts/train_sac_expert.py \\
        --task metaworld/drawer-close --steps 30000 --eval-every 5000

Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


def evaluate(abstraction, task, model, episodes: int, seed: int) -> tuple[float, float]:
    """Success rate and mean env return of the deterministic policy over ``episodes`` episodes."""
    env = abstraction.make_env(task, seed=seed)
    successes, returns = 0, []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        done, ok, ret = False, False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, info = env.step(action)
            ret += float(r)
            ok = ok or abstraction.success(env, info)
            done = terminated or truncated
        successes += int(ok)
        returns.append(ret)
    env.close()
    return successes / episodes, sum(returns) / len(returns)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="metaworld/drawer-close")
    p.add_argument("--steps", type=int, default=30000)
    p.add_argument("--eval-every", type=int, default=5000)
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="", help="write the curve as JSON here")
    args = p.parse_args()

    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from t2r_metaworld import MetaWorldAbstraction, expert_reward_code, task_info

    from t2r_core.rewardfn import compile_reward
    from t2r_core.wrapper import RewardWrapper

    torch.set_num_threads(1)
    abstraction = MetaWorldAbstraction()
    task = next(t for t in abstraction.tasks() if t.id == args.task)
    hp = dict(task.trainer_defaults["sb3-sac"])
    reward = compile_reward(expert_reward_code(task_info(task).name), abstraction=abstraction.describe(task))
    env = RewardWrapper(abstraction.make_env(task, seed=args.seed), abstraction, reward)

    model = SAC(
        "MlpPolicy",
        env,
        gamma=hp["gamma"],
        learning_rate=hp["learning_rate"],
        tau=hp["tau"],
        train_freq=hp["train_freq"],
        gradient_steps=hp["gradient_steps"],
        target_update_interval=hp["target_update_interval"],
        learning_starts=hp["learning_starts"],
        batch_size=hp["batch_size"],
        ent_coef=hp["ent_coef"],
        policy_kwargs={"net_arch": list(hp["net_arch"])},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    curve: list[dict] = []
    t0 = time.time()

    class Eval(BaseCallback):
        def _on_step(self) -> bool:
            n = self.num_timesteps
            if n % args.eval_every == 0:
                sr, ret = evaluate(abstraction, task, self.model, args.eval_episodes, 1000 + args.seed)
                wall = time.time() - t0
                curve.append({"steps": n, "success_rate": sr, "mean_env_return": ret, "wall_s": round(wall, 1)})
                print(f"steps {n:6d}  success {sr:.2f}  env return {ret:7.1f}  wall {wall:6.0f}s", flush=True)
            return True

    model.learn(total_timesteps=args.steps, callback=Eval())
    wall = time.time() - t0
    final = curve[-1]["success_rate"] if curve else float("nan")
    summary = {
        "task": task.id,
        "steps": args.steps,
        "wall_s": round(wall, 1),
        "steps_per_s": round(args.steps / wall, 1),
        "final_success_rate": final,
        "eval_episodes": args.eval_episodes,
        "curve": curve,
    }
    print(json.dumps(summary))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(summary, f, indent=1)


if __name__ == "__main__":
    main()
