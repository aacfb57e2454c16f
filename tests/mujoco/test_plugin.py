"""The t2r-mujoco distribution as the core sees it: entry point, tasks, trainer defaults,
expert rewards (checked, compiled and run by the core's sandboxed compiler), knowledge."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

INSTRUCTIONS = {
    "mujoco/hopper-move-forward": "Control the Hopper to move in the forward direction.",
    "mujoco/hopper-front-flip": "Control the Hopper to front flip in the forward direction.",
    "mujoco/hopper-back-flip": "Control the Hopper to back flip.",
    "mujoco/ant-move-forward": "Control the Ant to move in the forward direction.",
    "mujoco/ant-wave-leg": "Control the Ant to stay in place while waving its right front leg.",
    "mujoco/ant-lie-down": "Control the Ant to lie down.",
}


def test_registered_through_the_entry_point():
    from t2r_core.plugins import Registry

    reg = Registry(["t2r_mujoco"])
    info = reg.plugins["t2r_mujoco"]
    assert info.status == "ok" and info.distribution == "t2r-mujoco"
    assert sorted(info.registers["tasks"]) == sorted(INSTRUCTIONS)
    for tid, instruction in INSTRUCTIONS.items():
        task, ab = reg.task(tid)
        assert task.instruction == instruction
        assert task.family == "mujoco" and ab.family == "mujoco"
        assert task.success and task.robot and task.action_space
        assert task.default_trainer == "sb3-ppo"
        assert task.has_oracle == tid.endswith("move-forward")


def test_plugin_import_is_light():
    code = (
        "import sys, json; from t2r_core.plugins import Registry; r = Registry(['t2r_mujoco']); "
        "r.tasks['mujoco/hopper-back-flip'][1].describe(r.tasks['mujoco/hopper-back-flip'][0]); "
        "print(json.dumps([m for m in ('mujoco', 'gymnasium', 'torch', 'stable_baselines3') if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_trainer_defaults_follow_the_paper(tasks):
    for task in tasks.values():
        hp = task.trainer_defaults["sb3-ppo"]
        assert hp["gamma"] == 0.99 and hp["n_epochs"] == 10 and hp["learning_rate"] == 3e-4
        assert hp["n_envs"] == 8 and hp["batch_size"] == 64 and list(hp["net_arch"]) == [256, 256]
        assert hp["n_steps"] * hp["n_envs"] == 2048
        assert hp["max_episode_steps"] == 200 == task.max_episode_steps
        assert hp["total_steps"] > 0


def test_flip_and_pose_tasks_do_not_terminate(ab, tasks):
    for name in ("hopper-front-flip", "hopper-back-flip", "ant-wave-leg", "ant-lie-down"):
        env = ab.make_env(tasks[name], seed=0)
        assert env.unwrapped._terminate_when_unhealthy is False
        env.close()
    env = ab.make_env(tasks["hopper-move-forward"], seed=0, max_episode_steps=50)
    assert env.unwrapped._terminate_when_unhealthy is True
    assert env.spec.max_episode_steps == 50
    env.close()


def test_examples_are_the_shipped_expert_files(ab):
    from t2r_mujoco.abstraction import expert_code

    exs = ab.examples()
    assert sorted(e.task_id for e in exs) == sorted(INSTRUCTIONS)
    for e in exs:
        assert e.family == "mujoco" and e.provenance == "expert"
        assert e.instruction == INSTRUCTIONS[e.task_id]
        assert e.code == expert_code(e.task_id.split("/")[1])
        assert "def compute_dense_reward(self, action)" in e.code


@pytest.mark.parametrize("task_id", sorted(INSTRUCTIONS))
def test_expert_rewards_pass_the_core_checks_and_run(ab, tasks, task_id):
    from t2r_core.rewardfn import compile_reward

    task = tasks[task_id.split("/")[1]]
    code = next(e.code for e in ab.examples() if e.task_id == task_id)
    # static checks resolve every self.<chain> against the description: only described attributes
    fn = compile_reward(code, abstraction=ab.describe(task))
    env = ab.make_env(task, seed=0)
    view = ab.view(env)
    rng = np.random.default_rng(0)
    values = []
    for _ in range(2):
        env.reset(seed=int(rng.integers(1000)))
        for _ in range(40):
            a = rng.uniform(-1, 1, env.action_space.shape)
            _, _, term, trunc, _ = env.step(a)
            r = fn(view, a)
            r = r[0] if isinstance(r, tuple) else r
            assert isinstance(r, float) and math.isfinite(r)
            values.append(r)
            if term or trunc:
                break
    assert np.std(values) > 0  # it reacts to the state
    env.close()


def test_knowledge(ab, tasks):
    k = ab.knowledge(tasks["hopper-back-flip"])
    assert "pitch_unwrapped" in k and "+x" in k
    assert "up_z" in ab.knowledge(tasks["ant-lie-down"])


def test_reward_wrapper_keeps_state_and_env_reward(ab, tasks):
    from t2r_core.rewardfn import compile_reward
    from t2r_core.wrapper import RewardWrapper

    code = (
        "def compute_dense_reward(self, action) -> float:\n"
        "    if self.time < 1.5 * self.dt or not hasattr(self, 'prev_x'):\n"
        "        self.prev_x = self.robot.torso.position[0]\n"
        "    dx = self.robot.torso.position[0] - self.prev_x\n"
        "    self.prev_x = self.robot.torso.position[0]\n"
        "    return dx / self.dt\n"
    )
    task = tasks["hopper-move-forward"]
    env = RewardWrapper(ab.make_env(task, seed=0), ab, compile_reward(code, abstraction=ab.describe(task)))
    env.reset(seed=0)
    for i in range(10):
        _, r, _, _, info = env.step(np.array([0.5, -0.5, 0.2]))
        # first call of the episode: self.time == self.dt, the code starts its own state
        # later: the stored float is not a live view, so dx/dt is the env's own x velocity
        assert r == (0.0 if i == 0 else pytest.approx(info["x_velocity"], rel=1e-6, abs=1e-9))
        assert "env_reward" in info and "success" in info
    env.close()
