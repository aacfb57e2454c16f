"""The ``pendulum`` environment family: swing the pendulum up and keep it upright.

Only the public API of text2reward is used. Gymnasium is imported inside the
methods that need it, so ``t2r plugins list`` stays fast.
"""

from __future__ import annotations

import math
from typing import Any

from t2r_core import RewardExample, TaskSpec, hookimpl

UPRIGHT_COS = 0.95  # |angle| < ~18 degrees
HOLD_STEPS = 50  # consecutive upright steps that count as success

SWING_UP = TaskSpec(
    id="pendulum/swing-up",
    family="pendulum",
    instruction="Swing the pendulum up and keep it upright.",
    env_id="Pendulum-v1",
    success=f"the pendulum stays within 18 degrees of upright (cos(angle) > {UPRIGHT_COS}) "
    f"for {HOLD_STEPS} consecutive steps",
    max_episode_steps=200,
    default_trainer="sb3-sac",
    trainer_defaults={
        "sb3-sac": {"total_steps": 12000, "learning_starts": 1000, "learning_rate": 1e-3, "gamma": 0.98},
        "sb3-ppo": {"total_steps": 100000, "n_envs": 4, "n_steps": 1024, "gae_lambda": 0.95, "gamma": 0.9},
    },
    has_oracle=True,
    robot="a torque-controlled pendulum hanging from a pivot",
    action_space="Box(-2.0, 2.0, (1,)): the torque applied at the pivot (N m)",
)

DESCRIPTION = """\
class Pendulum:
    self.angle : float  # angle from upright in [-pi, pi] (rad); 0 is upright, +-pi hangs down
    self.angular_velocity : float  # rad/s, in [-8, 8]
    self.tip_position : np.ndarray[(2,)]  # x, y of the tip relative to the pivot (m); y = 1 when upright
    self.max_torque : float  # the largest torque an action can apply (N m)
class Env:
    self.pendulum : Pendulum
    self.dt : float  # seconds per step
"""

EXPERT_REWARD = '''\
import numpy as np


def compute_dense_reward(self, action) -> float:
    # Upright is angle 0: penalise the squared angle (dominant term),
    # damp the motion near the top and keep the torque small.
    angle = self.pendulum.angle
    velocity = self.pendulum.angular_velocity
    reward = -(angle ** 2) - 0.1 * velocity ** 2 - 0.001 * float(np.sum(np.square(action)))
    # Bonus when near upright so that holding it is clearly best.
    if np.cos(angle) > 0.95:
        reward += 1.0
    return float(reward)
'''


class PendulumState:
    """The ``self.pendulum`` of reward code: reads the live env state."""

    def __init__(self, env: Any) -> None:
        self._env = env.unwrapped

    @property
    def angle(self) -> float:
        th = float(self._env.state[0])
        return (th + math.pi) % (2 * math.pi) - math.pi

    @property
    def angular_velocity(self) -> float:
        return float(self._env.state[1])

    @property
    def tip_position(self):
        import numpy as np

        th = float(self._env.state[0])
        return np.array([math.sin(th), math.cos(th)])

    @property
    def max_torque(self) -> float:
        return float(self._env.max_torque)


class PendulumView:
    """The run-time ``self`` of reward code (the root class ``Env`` of the description)."""

    def __init__(self, env: Any) -> None:
        self.pendulum = PendulumState(env)
        self.dt = float(env.unwrapped.dt)


def _success_wrapper(env: Any) -> Any:
    import gymnasium as gym

    class UprightTracker(gym.Wrapper):
        """Counts consecutive upright steps; ``info["success"]`` latches once held long enough."""

        def reset(self, **kwargs):
            self._run = 0
            self._done = False
            obs, info = self.env.reset(**kwargs)
            info.update(upright_steps=0, success=False)
            return obs, info

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            th = float(self.env.unwrapped.state[0])
            self._run = self._run + 1 if math.cos(th) > UPRIGHT_COS else 0
            self._done = self._done or self._run >= HOLD_STEPS
            info.update(upright_steps=self._run, success=self._done)
            return obs, reward, terminated, truncated, info

    return UprightTracker(env)


class PendulumFamily:
    """The EnvAbstraction of the ``pendulum`` family."""

    family = "pendulum"

    def tasks(self) -> list[TaskSpec]:
        return [SWING_UP]

    def describe(self, task: TaskSpec) -> str:
        return DESCRIPTION

    def knowledge(self, task: TaskSpec) -> str:
        return "The angle is already wrapped to [-pi, pi]; cos(angle) is 1 when upright and -1 when hanging down."

    def make_env(self, task: TaskSpec, *, seed: int | None = None, render_mode: str | None = None) -> Any:
        import gymnasium as gym

        env = gym.make(task.env_id, render_mode=render_mode, max_episode_steps=task.max_episode_steps)
        env = _success_wrapper(env)
        if seed is not None:
            env.reset(seed=seed)
            env.action_space.seed(seed)
        return env

    def view(self, env: Any) -> PendulumView:
        return PendulumView(env)

    def success(self, env: Any, info: dict) -> bool:
        return bool(info.get("success", False))

    def examples(self) -> list[RewardExample]:
        return [
            RewardExample(
                instruction=SWING_UP.instruction,
                code=EXPERT_REWARD,
                task_id=SWING_UP.id,
                family="pendulum",
                provenance="expert",
            )
        ]


@hookimpl
def register_envs(register):
    register(PendulumFamily())
