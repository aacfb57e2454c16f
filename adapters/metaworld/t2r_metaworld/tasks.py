"""The ten MetaWorld tasks of the Text2Reward paper, as :class:`TaskSpec` objects.

This module is imported by ``t2r plugins list`` and ``t2r tasks list``: it must
stay free of heavy imports (no mujoco, no metaworld, no gymnasium envs).
"""

from __future__ import annotations

from dataclasses import dataclass

from t2r_core.protocols import TaskSpec

__all__ = ["FAMILY", "MetaWorldTask", "TASK_TABLE", "TASKS", "SAC_DEFAULTS", "ROBOT", "ACTION_SPACE", "task_info"]

FAMILY = "metaworld"
MAX_EPISODE_STEPS = 500

ROBOT = (
    "a Sawyer robot arm with a two-finger parallel gripper, controlled in end-effector position "
    "(a mocap target moved by each action; the gripper keeps a fixed downward orientation)"
)
ACTION_SPACE = (
    "Box(-1, 1, (4,), float32): action[0:3] = dx, dy, dz, moving the end-effector target by action * 0.01 m "
    "per step along the world x, y, z axes; action[3] = gripper effort, +1 closes the fingers and -1 opens them"
)

# The paper's SAC hyper-parameters for MetaWorld (Text2Reward, appendix table).
SAC_DEFAULTS: dict[str, object] = {
    "gamma": 0.99,
    "target_update_interval": 2,
    "learning_rate": 3e-4,
    "train_freq": 1,
    "tau": 5e-3,
    "gradient_steps": 1,
    "learning_starts": 4000,
    "net_arch": [256, 256, 256],
    "batch_size": 512,
    "ent_coef": "auto_0.1",  # learned temperature, initialised at 0.1
    "max_episode_steps": MAX_EPISODE_STEPS,
    "total_steps": 1_000_000,
}


@dataclass(frozen=True)
class MetaWorldTask:
    """What the adapter needs to know about one task beyond its :class:`TaskSpec`."""

    name: str  # our task name, e.g. "drawer-open"
    env_name: str  # MetaWorld's, e.g. "drawer-open-v3"
    instruction: str
    success: str
    obj: str  # the object kind: drawer, window, button, puck, lock, door, handle
    policy: str  # the class name in metaworld.policies


TASK_TABLE: tuple[MetaWorldTask, ...] = (
    MetaWorldTask(
        "drawer-open",
        "drawer-open-v3",
        "Open a drawer by its handle.",
        "the drawer handle is within 0.03 m of the goal (the fully-open position), as MetaWorld's info['success']",
        "drawer",
        "SawyerDrawerOpenV3Policy",
    ),
    MetaWorldTask(
        "drawer-close",
        "drawer-close-v3",
        "Close a drawer by its handle.",
        "the drawer handle is within 0.065 m of the goal (the closed position), as MetaWorld's info['success']",
        "drawer",
        "SawyerDrawerCloseV3Policy",
    ),
    MetaWorldTask(
        "window-open",
        "window-open-v3",
        "Push and open a sliding window by its handle.",
        "the window handle is within 0.05 m of the goal along x (window slid open), as MetaWorld's info['success']",
        "window",
        "SawyerWindowOpenV3Policy",
    ),
    MetaWorldTask(
        "window-close",
        "window-close-v3",
        "Push and close a sliding window by its handle.",
        "the window handle is within 0.05 m of the goal along x (window slid shut), as MetaWorld's info['success']",
        "window",
        "SawyerWindowCloseV3Policy",
    ),
    MetaWorldTask(
        "button-press",
        "button-press-v3",
        "Press a button in y coordination.",
        "the button face is within 0.02 m of the goal along y (pressed in), as MetaWorld's info['success']",
        "button",
        "SawyerButtonPressV3Policy",
    ),
    MetaWorldTask(
        "sweep-into",
        "sweep-into-v3",
        "Sweep a puck from the initial position into a hole.",
        "the puck is within 0.05 m of the hole in the x-y plane, as MetaWorld's info['success']",
        "puck",
        "SawyerSweepIntoV3Policy",
    ),
    MetaWorldTask(
        "door-unlock",
        "door-unlock-v3",
        "Unlock the door by rotating the lock counter-clockwise.",
        "the lock lever tip is within 0.02 m of the goal along x (lock turned open), as MetaWorld's info['success']",
        "lock",
        "SawyerDoorUnlockV3Policy",
    ),
    MetaWorldTask(
        "door-close",
        "door-close-v3",
        "Close a door with a revolving joint by pushing the door's handle.",
        "the door handle is within 0.08 m of the goal (the closed position), as MetaWorld's info['success']",
        "door",
        "SawyerDoorCloseV3Policy",
    ),
    MetaWorldTask(
        "handle-press",
        "handle-press-v3",
        "Press a handle down.",
        "the handle end is within 0.05 m of the goal height (pressed down), as MetaWorld's info['success']",
        "handle",
        "SawyerHandlePressV3Policy",
    ),
    MetaWorldTask(
        "handle-press-side",
        "handle-press-side-v3",
        "Press a handle down sideways.",
        "the handle end is within 0.05 m of the goal height (pressed down), as MetaWorld's info['success']",
        "handle",
        "SawyerHandlePressSideV3Policy",
    ),
)

_BY_ID = {f"{FAMILY}/{t.name}": t for t in TASK_TABLE}


def _spec(t: MetaWorldTask) -> TaskSpec:
    return TaskSpec(
        id=f"{FAMILY}/{t.name}",
        family=FAMILY,
        instruction=t.instruction,
        env_id="Meta-World/MT1",
        success=t.success,
        env_kwargs={"env_name": t.env_name},
        max_episode_steps=MAX_EPISODE_STEPS,
        default_trainer="sb3-sac",
        trainer_defaults={"sb3-sac": dict(SAC_DEFAULTS)},
        has_oracle=True,
        robot=ROBOT,
        action_space=ACTION_SPACE,
        tags=("manipulation", "sawyer", t.obj),
    )


TASKS: tuple[TaskSpec, ...] = tuple(_spec(t) for t in TASK_TABLE)


def task_info(task: TaskSpec | str) -> MetaWorldTask:
    """The adapter's record of ``task`` (a spec or an id like ``metaworld/drawer-open``)."""
    task_id = task if isinstance(task, str) else task.id
    if "/" not in task_id:
        task_id = f"{FAMILY}/{task_id}"
    try:
        return _BY_ID[task_id]
    except KeyError:
        raise KeyError(f"unknown MetaWorld task {task_id!r}; known: {', '.join(sorted(_BY_ID))}") from None
