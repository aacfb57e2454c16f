"""The six MuJoCo tasks of the paper, their success criteria and trainer defaults.

Nothing here imports mujoco or gymnasium: :func:`tasks` is cheap.
"""

from __future__ import annotations

import math
from typing import Any

from t2r_core.protocols import TaskSpec

__all__ = ["TASKS", "tasks", "ppo_defaults", "CRITERIA"]

# ----------------------------------------------------------------- criteria
# Every threshold of every success criterion lives here; the tracker
# (t2r_mujoco.tracker) and the TaskSpec.success texts both read them.
CRITERIA: dict[str, dict[str, float]] = {
    "hopper-move-forward": {"distance": 2.0},
    "hopper-front-flip": {"rotation": 2 * math.pi, "upright_pitch": 0.5, "min_z": 0.7},
    "hopper-back-flip": {"rotation": 2 * math.pi, "upright_pitch": 0.5, "min_z": 0.7},
    "ant-move-forward": {"distance": 2.0},
    "ant-wave-leg": {
        "max_drift": 0.5,  # m, torso xy distance from its start, at every step so far
        "window": 40,  # steps (2 s) over which the oscillation is measured
        "amplitude": 0.1,  # m, peak-to-peak height of the front-right foot tip in the window
        "swings": 3,  # direction reversals of that foot's height in the window (>= 1.5 periods)
        "lift": 0.2,  # m, the foot tip's highest point in the window (on the ground it is ~0.09)
        "max_bob": 0.1,  # m, torso height range in the window: the body stays steady
        "min_up": 0.8,  # torso up-vector z, at every step of the window: not tumbling
    },
    "ant-lie-down": {"max_z": 0.40, "max_speed": 0.1, "min_up": 0.9, "hold": 10},
}

MOVE_FORWARD_TOTAL_STEPS = 200_000
FLIP_TOTAL_STEPS = 300_000
ANT_TOTAL_STEPS = 300_000


def ppo_defaults(total_steps: int, max_episode_steps: int = 200) -> dict[str, Any]:
    """The paper's PPO hyper-parameters for MuJoCo (Text2Reward, appendix table).

    ``n_steps`` is per env, as stable-baselines3 counts it: 2048 transitions per
    update in total across the ``n_envs`` envs (``2048 // n_envs`` each).
    """
    n_envs = 8
    return {
        "gamma": 0.99,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "n_envs": n_envs,
        "batch_size": 64,
        "net_arch": [256, 256],
        "n_steps": 2048 // n_envs,
        "rollout_steps": 2048,
        "max_episode_steps": max_episode_steps,
        "total_steps": total_steps,
    }


_HOPPER_ROBOT = "Hopper (gymnasium Hopper-v5): a planar one-legged robot with torso, thigh, leg and foot"
_HOPPER_ACTION = (
    "Box(-1, 1, (3,)): torques on the thigh, leg and foot joints (scaled by gear 200), in that order"
)
_ANT_ROBOT = "Ant (gymnasium Ant-v5): a quadruped with a spherical torso and four two-segment legs"
_ANT_ACTION = (
    "Box(-1, 1, (8,)): torques (gear 150) in the order front_right hip, front_right ankle, front_left hip, "
    "front_left ankle, back_left hip, back_left ankle, back_right hip, back_right ankle"
)


def _c(name: str, key: str) -> float:
    return CRITERIA[name][key]


def _spec(
    name: str,
    instruction: str,
    env_id: str,
    success: str,
    *,
    env_kwargs: dict[str, Any] | None = None,
    has_oracle: bool = False,
    total_steps: int,
    tags: tuple[str, ...] = (),
) -> TaskSpec:
    hopper = env_id.startswith("Hopper")
    return TaskSpec(
        id=f"mujoco/{name}",
        family="mujoco",
        instruction=instruction,
        env_id=env_id,
        success=success,
        env_kwargs=env_kwargs or {},
        max_episode_steps=200,
        default_trainer="sb3-ppo",
        trainer_defaults={"sb3-ppo": ppo_defaults(total_steps)},
        has_oracle=has_oracle,
        batched=False,
        robot=_HOPPER_ROBOT if hopper else _ANT_ROBOT,
        action_space=_HOPPER_ACTION if hopper else _ANT_ACTION,
        tags=("locomotion", "hopper" if hopper else "ant", *tags),
    )


_NO_TERMINATION = {"terminate_when_unhealthy": False}

TASKS: tuple[TaskSpec, ...] = (
    _spec(
        "hopper-move-forward",
        "Control the Hopper to move in the forward direction.",
        "Hopper-v5",
        "At the episode's time limit (200 steps = 1.6 s by default) the Hopper is still healthy (gymnasium's "
        "test: torso z > 0.7 m, |pitch| < 0.2 rad, |state| < 100; an unhealthy Hopper ends the episode early, "
        f"which fails it) and its torso is at least {_c('hopper-move-forward', 'distance'):.1f} m ahead (+x) "
        "of its x at reset.",
        has_oracle=True,
        total_steps=MOVE_FORWARD_TOTAL_STEPS,
    ),
    _spec(
        "hopper-front-flip",
        "Control the Hopper to front flip in the forward direction.",
        "Hopper-v5",
        "The torso's unwrapped pitch has grown by at least 2*pi since reset (a full forward rotation, "
        f"torso top towards +x) and, at that step or later, the torso is upright again (|pitch| < "
        f"{_c('hopper-front-flip', 'upright_pitch')} rad wrapped) with its centre above "
        f"{_c('hopper-front-flip', 'min_z')} m. Falling does not end the episode.",
        env_kwargs=_NO_TERMINATION,
        total_steps=FLIP_TOTAL_STEPS,
        tags=("flip",),
    ),
    _spec(
        "hopper-back-flip",
        "Control the Hopper to back flip.",
        "Hopper-v5",
        "The torso's unwrapped pitch has decreased by at least 2*pi since reset (a full backward rotation, "
        f"torso top towards -x) and, at that step or later, the torso is upright again (|pitch| < "
        f"{_c('hopper-back-flip', 'upright_pitch')} rad wrapped) with its centre above "
        f"{_c('hopper-back-flip', 'min_z')} m. Falling does not end the episode.",
        env_kwargs=_NO_TERMINATION,
        total_steps=FLIP_TOTAL_STEPS,
        tags=("flip",),
    ),
    _spec(
        "ant-move-forward",
        "Control the Ant to move in the forward direction.",
        "Ant-v5",
        "At the episode's time limit (200 steps = 10 s by default) the Ant is still healthy (gymnasium's test: "
        "torso z in [0.2, 1.0], state finite; an unhealthy Ant ends the episode early, which fails it) and its "
        f"torso is at least {_c('ant-move-forward', 'distance'):.1f} m ahead (+x) of its x at reset.",
        has_oracle=True,
        total_steps=ANT_TOTAL_STEPS,
    ),
    _spec(
        "ant-wave-leg",
        "Control the Ant to stay in place while waving its right front leg.",
        "Ant-v5",
        f"The torso has stayed within {_c('ant-wave-leg', 'max_drift')} m (xy) of its start at every step so far, "
        f"and over the last {int(_c('ant-wave-leg', 'window'))} steps (2 s) the front-right foot tip's height spans "
        f"at least {_c('ant-wave-leg', 'amplitude')} m peak to peak with at least {int(_c('ant-wave-leg', 'swings'))} "
        "up/down reversals (each swing at least half that span) and reaches "
        f"{_c('ant-wave-leg', 'lift')} m, while the torso stays steady (its height varies by at most "
        f"{_c('ant-wave-leg', 'max_bob')} m) and level (up-vector z > {_c('ant-wave-leg', 'min_up')}).",
        env_kwargs=_NO_TERMINATION,
        total_steps=ANT_TOTAL_STEPS,
    ),
    _spec(
        "ant-lie-down",
        "Control the Ant to lie down.",
        "Ant-v5",
        f"For {int(_c('ant-lie-down', 'hold'))} consecutive steps the torso centre is below "
        f"{_c('ant-lie-down', 'max_z')} m (it starts at 0.75 m and stands at about 0.62 m), its speed is under "
        f"{_c('ant-lie-down', 'max_speed')} m/s and it is belly-down (up-vector z > {_c('ant-lie-down', 'min_up')}).",
        env_kwargs=_NO_TERMINATION,
        total_steps=ANT_TOTAL_STEPS,
    ),
)


def tasks() -> tuple[TaskSpec, ...]:
    """All tasks of the family."""
    return TASKS
