"""The ``mujoco`` environment family: Hopper and Ant tasks of Text2Reward.

:class:`MuJoCoLocomotion` implements :class:`t2r_core.protocols.EnvAbstraction`
plus the optional ``knowledge(task)`` capability. Importing this module is
cheap; mujoco and gymnasium are imported when an env is made.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any

from t2r_core.protocols import RewardExample, TaskSpec
from t2r_mujoco.descriptions import ANT, HOPPER
from t2r_mujoco.tasks import CRITERIA, TASKS

__all__ = ["MuJoCoLocomotion", "expert_code", "KNOWLEDGE"]

KNOWLEDGE: dict[str, str] = {
    "common": (
        "- Forward is +x: reward the torso's x velocity (self.robot.torso.velocity[0]) to move forward.\n"
        "- Arrays on self are live views of the simulator; use .copy() before keeping one in an attribute "
        "of self across steps (e.g. self.last_position = self.robot.torso.position.copy()).\n"
        "- self.time is the simulated time since the last reset; the first reward call of an episode sees "
        "self.time == self.dt, so `if self.time < 1.5 * self.dt:` detects a new episode (reset your own state).\n"
        "- Rewards of a few units per step work well; penalise large actions lightly "
        "(e.g. 1e-3 * np.sum(np.square(action)))."
    ),
    "hopper": (
        "- The Hopper's pitch is its rotation about the y axis; > 0 leans forward. self.robot.torso.pitch is "
        "wrapped to [-pi, pi), so it jumps by 2*pi during a flip: use pitch_unwrapped (continuous) to measure "
        "how far it has rotated, and angular_velocity[1] (pitch rate) to reward spinning.\n"
        "- A front flip is a forward rotation (pitch_unwrapped grows to +2*pi); a back flip is backward "
        "(pitch_unwrapped falls to -2*pi). Jumping high (torso z) gives time to rotate.\n"
        "- The Hopper stands with torso z = 1.25; it is considered fallen below z = 0.7."
    ),
    "ant": (
        "- The Ant's torso is level when up_z is 1; roll, pitch and yaw are from its quaternion (w, x, y, z).\n"
        "- Legs are named by position: front = +x, left = +y. A leg's foot is lifted by reducing |ankle.angle| "
        "(towards 0.52) and pushed down by increasing it (towards 1.22); hips swing legs horizontally.\n"
        "- On three legs the Ant tips towards the lifted one: to raise a foot, first swing the other legs' "
        "hips so their feet move under the body's centre (towards the lifted leg's corner).\n"
        "- Torso height: 0.75 at reset, about 0.62 standing on straightened legs, about 0.37 resting "
        "with the ankles relaxed."
    ),
}


def expert_code(task_name: str) -> str:
    """Source of the shipped expert reward of a task (``hopper-front-flip`` -> experts/hopper_front_flip.py)."""
    fname = task_name.replace("-", "_") + ".py"
    return resources.files("t2r_mujoco").joinpath("experts", fname).read_text()


class MuJoCoLocomotion:
    """Hopper-v5 and Ant-v5 locomotion tasks (family ``mujoco``)."""

    family = "mujoco"

    def tasks(self) -> Sequence[TaskSpec]:
        return TASKS

    def _task(self, task: TaskSpec | str) -> TaskSpec:
        if isinstance(task, TaskSpec):
            return task
        for t in TASKS:
            if task in (t.id, t.name):
                return t
        raise KeyError(f"unknown mujoco task {task!r}")

    def describe(self, task: TaskSpec) -> str:
        return HOPPER if self._task(task).env_id.startswith("Hopper") else ANT

    def knowledge(self, task: TaskSpec) -> str:
        t = self._task(task)
        robot = "hopper" if t.env_id.startswith("Hopper") else "ant"
        return KNOWLEDGE["common"] + "\n" + KNOWLEDGE[robot]

    def criteria(self, task: TaskSpec) -> Mapping[str, float]:
        """The thresholds of the task's success criterion."""
        return dict(CRITERIA[self._task(task).name])

    def make_env(
        self,
        task: TaskSpec,
        *,
        seed: int | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        **env_kwargs: Any,
    ) -> Any:
        """``gymnasium.make(task.env_id)`` with the task's kwargs, wrapped in the success tracker.

        ``max_episode_steps`` defaults to the task's (200, the paper's setting);
        extra keyword arguments go to the gymnasium env (e.g. ``reset_noise_scale``).
        """
        os.environ.setdefault("MUJOCO_GL", "egl")
        import gymnasium as gym

        from t2r_mujoco.tracker import TrackerWrapper

        t = self._task(task)
        kwargs = {**dict(t.env_kwargs), **env_kwargs}
        env = gym.make(
            t.env_id,
            max_episode_steps=max_episode_steps or t.max_episode_steps,
            render_mode=render_mode,
            **kwargs,
        )
        env = TrackerWrapper(env, t.name)
        if seed is not None:
            env.reset(seed=seed)
            env.action_space.seed(seed)
        return env

    def view(self, env: Any) -> Any:
        from t2r_mujoco.views import make_view

        return make_view(env)

    def success(self, env: Any, info: Mapping[str, Any]) -> bool:
        return bool(info.get("success", False))

    def examples(self) -> Sequence[RewardExample]:
        return [
            RewardExample(
                instruction=t.instruction,
                code=expert_code(t.name),
                task_id=t.id,
                family=self.family,
                provenance="expert",
            )
            for t in TASKS
        ]
