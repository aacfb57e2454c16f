"""The ``metaworld`` environment family: ten Sawyer tasks of MetaWorld v3 (metaworld 3.1.1).

Nothing heavy is imported at module level: metaworld, mujoco and gymnasium are
imported inside the methods that build envs or views.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from importlib import resources
from typing import Any

from t2r_core.protocols import RewardExample, TaskSpec
from t2r_metaworld.descriptions import describe as _describe
from t2r_metaworld.tasks import FAMILY, TASKS, task_info

__all__ = ["MetaWorldAbstraction", "expert_reward_code"]

KNOWLEDGE_COMMON = """\
MetaWorld conventions:
- World frame in metres: +x is to the robot's right, +y points away from the robot base across the table, +z is up; \
the table top is at about z = 0 (z = 0.05 in sweep-into, whose table has the hole).
- Each env step lasts dt = 0.0125 s. action[0:3] moves the end-effector target by action * 0.01 m (so at most 1 cm \
per axis per step) and the arm follows it; the gripper's orientation is fixed (fingers pointing down).
- action[3] is the gripper effort: +1 closes the fingers, -1 opens them; self.robot.gripper_openness reports the \
result (1 = open, 0 = closed).
- Episodes last 500 steps and do not end on success; a good reward stays highest while the goal state is held.
- The reward's scale is free; MetaWorld's own rewards lie in [0, 10]. Smooth, bounded terms (e.g. 1 - tanh(k * d) \
or exp(-k * d) of a distance d) train better with SAC than raw negative distances.
"""

KNOWLEDGE_TASK: dict[str, str] = {
    "drawer": "The drawer slides along y: it opens towards the robot (-y) and closes away from it (+y). "
    "Its handle sticks out on the robot's side; the gripper can hook it from above or push the drawer front.",
    "window": "The window pane slides along x; the handle sticks out towards the robot (-y). "
    "Pushing the handle sideways with the closed or open gripper is enough; no grasp is needed.",
    "button": "The button sticks out of a box towards the robot (-y) and is pressed in by moving along +y.",
    "puck": "The puck lies on the table; the hole is a cut-out in the table surface. Pushing the puck "
    "(or holding it between the fingers) towards the hole works; lifting is not needed.",
    "lock": "The lock is a lever on the door; pushing its tip down and towards +x turns it counter-clockwise.",
    "door": "The door starts wide open; pushing its handle (or the door leaf) around the hinge closes it.",
    "handle": "The handle pivots; pressing its free end down (-z) from above completes the task.",
}


@cache
def expert_reward_code(task_name: str) -> str:
    """The source of the expert reward shipped for ``task_name`` (e.g. ``drawer-open``)."""
    fname = task_name.replace("-", "_") + ".py"
    return resources.files("t2r_metaworld").joinpath("rewards", fname).read_text()


class MetaWorldAbstraction:
    """The EnvAbstraction of the ``metaworld`` family.

    Optional capabilities: :meth:`knowledge` (prompt background) and
    :meth:`expert_policy` (MetaWorld's scripted policies).
    """

    family = FAMILY

    def tasks(self) -> Sequence[TaskSpec]:
        return TASKS

    def describe(self, task: TaskSpec) -> str:
        return _describe(task)

    def knowledge(self, task: TaskSpec) -> str:
        """Background knowledge for the prompt: frame, action semantics, the task's object."""
        return KNOWLEDGE_COMMON + "- " + KNOWLEDGE_TASK[task_info(task).obj] + "\n"

    def make_env(
        self, task: TaskSpec, *, seed: int | None = None, render_mode: str | None = None, **kwargs: Any
    ) -> Any:
        """A MetaWorld MT1 env for ``task`` with the state wrapper the view needs.

        ``seed`` fixes MetaWorld's 50 goal variations and which one each reset
        draws. ``render_mode="rgb_array"`` renders from an upright free camera.
        Extra keyword arguments (``width``, ``height``) go to MetaWorld.
        """
        if render_mode is not None and not os.environ.get("DISPLAY"):
            os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering
        import gymnasium as gym
        import metaworld  # noqa: F401  (registers Meta-World/MT1)

        from t2r_metaworld.view import MetaWorldStateWrapper

        info = task_info(task)
        env = gym.make(
            "Meta-World/MT1",
            env_name=info.env_name,
            seed=seed,
            render_mode=render_mode,
            disable_env_checker=True,
            **kwargs,
        )
        return MetaWorldStateWrapper(env, info)

    def view(self, env: Any) -> Any:
        from t2r_metaworld.view import make_view

        return make_view(env)

    def success(self, env: Any, info: Mapping[str, Any]) -> bool:
        try:
            return bool(float(info.get("success", 0.0)) > 0.5)
        except (TypeError, ValueError):
            return False

    def oracle_reward(self, env: Any, info: Mapping[str, Any], reward: float) -> float:
        """MetaWorld's own dense reward (v2 reward functions) is the env's reward itself."""
        return float(reward)

    def examples(self) -> Sequence[RewardExample]:
        return [
            RewardExample(
                instruction=t.instruction,
                code=expert_reward_code(t.name),
                task_id=t.id,
                family=FAMILY,
                provenance="expert",
            )
            for t in TASKS
        ]

    def expert_policy(self, task: TaskSpec) -> Callable[[Any], Any] | None:
        """MetaWorld's scripted policy for ``task``: ``policy(obs) -> action`` (a 4-d float32 array)."""
        import numpy as np
        from metaworld import policies

        policy = getattr(policies, task_info(task).policy)()

        def act(obs: Any) -> Any:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "Constant(s) may be too high": MetaWorld clips, as intended
                a = policy.get_action(np.asarray(obs, dtype=np.float64))
            return np.clip(np.asarray(a, dtype=np.float32), -1.0, 1.0)

        return act
