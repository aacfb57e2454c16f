"""A tiny env family for the generation tests, loaded as an in-process plugin (and by the sandbox worker).

``toy/reach``: a point mass in the plane that must reach a goal. ``toy/fragile``:
the same, with view methods that misbehave (kill the process, fork) to test the
sandbox. ``toy/batched-reach``: four point masses at once, torch tensors.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np

from t2r_core import RewardExample, TaskSpec, hookimpl

REACH = TaskSpec(
    id="toy/reach",
    family="toy",
    instruction="Move the point mass to the goal and stop there.",
    env_id="ToyReach",
    success="the point is within 0.05 of the goal",
    max_episode_steps=50,
    robot="a point mass on a plane",
    action_space="Box(-1, 1, (2,)): the force along x and y",
)
FRAGILE = TaskSpec(
    id="toy/fragile",
    family="toy",
    instruction="Move the point mass to the goal without breaking anything.",
    env_id="ToyReach",
    success="the point is within 0.05 of the goal",
    max_episode_steps=50,
)
BATCHED = TaskSpec(
    id="toy/batched-reach",
    family="toy",
    instruction="Move every point mass to its goal.",
    env_id="ToyReachBatched",
    success="all points within 0.05 of their goals",
    max_episode_steps=50,
    batched=True,
)

DESCRIPTION = """\
class Agent:
    self.position : np.ndarray[(2,)]  # x, y of the point (m)
    self.velocity : np.ndarray[(2,)]  # m/s
class Goal:
    self.position : np.ndarray[(2,)]  # x, y of the goal (m)
    self.radius : float  # success radius (m)
class Env:
    self.agent : Agent
    self.goal : Goal
    self.dt : float  # seconds per step
    def distance_to_goal(self) -> float:  # |agent - goal|
"""
FRAGILE_DESCRIPTION = (
    DESCRIPTION
    + """\
    def crash(self) -> float:  # kills the process (tests the sandbox restart)
    def spawn(self) -> float:  # forks a process (refused in the sandbox)
"""
)
BATCHED_DESCRIPTION = """\
class Agents:
    self.position : torch.Tensor[(B, 2)]  # x, y of each point (m)
    self.velocity : torch.Tensor[(B, 2)]  # m/s
class Env:
    self.agents : Agents
    self.goal : torch.Tensor[(B, 2)]  # goal of each point
"""

EXPERT = """\
import numpy as np


def compute_dense_reward(self, action) -> float:
    # distance to the goal, plus a small action penalty
    dist = float(np.linalg.norm(self.goal.position - self.agent.position))
    return -dist - 0.01 * float(np.sum(np.square(action)))
"""


class ToyReachEnv(gym.Env):
    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-10, 10, (4,), np.float64)
        self.action_space = gym.spaces.Box(-1, 1, (2,), np.float32)
        self.pos = np.zeros(2)
        self.vel = np.zeros(2)
        self.goal = np.array([0.5, 0.5])
        self.dt = 0.05

    def reset(self, *, seed: int | None = None, options: Any = None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-1, 1, 2)
        self.vel = np.zeros(2)
        return np.concatenate([self.pos, self.vel]), {}

    def step(self, action):
        self.vel = 0.9 * self.vel + self.dt * np.clip(np.asarray(action, dtype=float), -1, 1)
        self.pos = self.pos + self.dt * self.vel
        d = float(np.linalg.norm(self.pos - self.goal))
        return np.concatenate([self.pos, self.vel]), -d, False, False, {"success": d < 0.05}


class BatchedReachEnv:
    """Four point masses, state as torch tensors (a minimal vector env)."""

    num_envs = 4

    def __init__(self) -> None:
        import torch

        self.torch = torch
        self.action_space = gym.spaces.Box(-1, 1, (4, 2), np.float32)
        self.pos = torch.zeros(4, 2)
        self.vel = torch.zeros(4, 2)
        self.goal = torch.full((4, 2), 0.5)
        self.unwrapped = self

    def reset(self, *, seed: int | None = None, options: Any = None):
        g = self.torch.Generator().manual_seed(seed or 0)
        self.pos = self.torch.rand(4, 2, generator=g) * 2 - 1
        self.vel = self.torch.zeros(4, 2)
        return self.pos.clone(), {}

    def step(self, action):
        a = self.torch.as_tensor(np.asarray(action), dtype=self.torch.float32)
        self.vel = 0.9 * self.vel + 0.05 * a
        self.pos = self.pos + 0.05 * self.vel
        z = np.zeros(4, dtype=bool)
        return self.pos.clone(), self.torch.zeros(4), z, z, {}

    def close(self) -> None:
        pass


class _Agent:
    def __init__(self, env: ToyReachEnv) -> None:
        self._env = env

    @property
    def position(self) -> np.ndarray:
        return self._env.pos

    @property
    def velocity(self) -> np.ndarray:
        return self._env.vel


class _Goal:
    def __init__(self, env: ToyReachEnv) -> None:
        self._env = env
        self.radius = 0.05

    @property
    def position(self) -> np.ndarray:
        return self._env.goal


class ToyView:
    def __init__(self, env: Any) -> None:
        e = env.unwrapped
        self._e = e
        self.agent = _Agent(e)
        self.goal = _Goal(e)
        self.dt = float(e.dt)

    def distance_to_goal(self) -> float:
        return float(np.linalg.norm(self._e.pos - self._e.goal))


class FragileView(ToyView):
    def crash(self) -> float:
        os._exit(3)

    def spawn(self) -> float:
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            os._exit(0)
        os.waitpid(pid, 0)
        return 0.0


class _BatchedAgents:
    def __init__(self, env: BatchedReachEnv) -> None:
        self._env = env

    @property
    def position(self):
        return self._env.pos

    @property
    def velocity(self):
        return self._env.vel


class BatchedView:
    def __init__(self, env: BatchedReachEnv) -> None:
        self._env = env
        self.agents = _BatchedAgents(env)

    @property
    def goal(self):
        return self._env.goal


class ToyFamily:
    family = "toy"

    def tasks(self) -> list[TaskSpec]:
        return [REACH, FRAGILE, BATCHED]

    def describe(self, task: TaskSpec) -> str:
        if task.id == FRAGILE.id:
            return FRAGILE_DESCRIPTION
        if task.batched:
            return BATCHED_DESCRIPTION
        return DESCRIPTION

    def knowledge(self, task: TaskSpec) -> str:
        return "The goal does not move during an episode."

    def prompt_extras(self, task: TaskSpec) -> dict[str, str]:
        return {"reward_parts": "1. the distance between the point and the goal;\n2. a small action penalty."}

    def make_env(self, task: TaskSpec, *, seed: int | None = None, render_mode: str | None = None) -> Any:
        env: Any = BatchedReachEnv() if task.batched else gym.wrappers.TimeLimit(ToyReachEnv(), task.max_episode_steps)
        if seed is not None:
            env.reset(seed=seed)
        return env

    def view(self, env: Any) -> Any:
        if isinstance(env, BatchedReachEnv):
            return BatchedView(env)
        return FragileView(env)

    def success(self, env: Any, info: dict) -> bool:
        return bool(info.get("success"))

    def examples(self) -> list[RewardExample]:
        return [
            RewardExample(REACH.instruction, EXPERT, REACH.id, "toy", "expert"),
            RewardExample(
                "Reach the goal quickly.", EXPERT.replace("0.01", "0.02"), "toy/quick-reach", "toy", "expert"
            ),
        ]


@hookimpl
def register_envs(register):
    register(ToyFamily())
