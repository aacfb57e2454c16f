"""Run-time views of a MetaWorld env (the ``self`` of reward code) and the state wrapper.

The view reads the live MuJoCo state (``env.unwrapped.data``) and the env's own
accessors (``tcp_center``, ``_get_pos_objects``, ``_target_pos``) on every
attribute access, so it is valid after every reset and step without copying
anything per step. Positions are returned as fresh arrays, so reward code may
keep them on ``self`` between steps.

Previous-step and initial values come from :class:`MetaWorldStateWrapper`,
which :meth:`MetaWorldAbstraction.make_env` installs: before each step it
copies the tracked points, after each reset it records them as initial values.

Imported lazily (it imports mujoco and gymnasium).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from t2r_metaworld.tasks import MetaWorldTask

__all__ = ["MetaWorldStateWrapper", "EnvView", "make_view", "find_state_wrapper", "CAMERA"]

# An upright free camera looking over the robot's right shoulder at the task
# objects (MetaWorld 3.1.1's corner cameras render upside down).
CAMERA: dict[str, Any] = {
    "lookat": np.array([0.0, 0.78, 0.15]),
    "distance": 1.2,
    "azimuth": 140.0,
    "elevation": -30.0,
}

# kind -> the body whose pose gives `position` / `quaternion` (and whose joint gives the joint value)
_OBJECT_BODY = {
    "drawer": "drawer_link",
    "window": "windowb_a",
    "button": "button",
    "puck": "obj",
    "lock": "lock_link",
    "door": "door_link",
    "handle": "handle_link",
}


def _object_point(u: Any, kind: str) -> np.ndarray:
    """The point the task measures (what MetaWorld puts in obs[4:7])."""
    return np.array(u._get_pos_objects(), dtype=np.float64).copy()


def tracked_points(u: Any, kind: str) -> dict[str, np.ndarray]:
    """The points whose previous and initial values the wrapper keeps."""
    return {"ee": np.asarray(u.tcp_center, dtype=np.float64).copy(), "obj": _object_point(u, kind)}


class MetaWorldStateWrapper(gym.Wrapper):
    """Keeps previous-step and initial positions for the view; re-seeds on ``reset(seed=...)``.

    ``reset(seed=s)`` re-seeds MetaWorld's task sampler (which ignores the
    ``seed`` argument of its own ``reset``), so the episode's object and goal
    positions are reproducible from ``s``.
    """

    def __init__(self, env: gym.Env, info: MetaWorldTask) -> None:
        super().__init__(env)
        self.task_info = info
        self.kind = info.obj
        self.prev: dict[str, np.ndarray] = {}
        self.init: dict[str, np.ndarray] = {}
        self.episode_step = 0
        u = env.unwrapped
        renderer = getattr(u, "mujoco_renderer", None)
        if renderer is not None and getattr(u, "render_mode", None) is not None:
            renderer.camera_id = -1
            renderer.default_cam_config = dict(CAMERA)
        self._record(initial=True)

    def _record(self, *, initial: bool = False) -> None:
        pts = tracked_points(self.env.unwrapped, self.kind)
        self.prev = {k: v.copy() for k, v in pts.items()}
        if initial:
            self.init = pts

    def _refresh(self, obs: Any) -> Any:
        """Recompute the kinematics after a reset, and the observation with them.

        Some MetaWorld v3 tasks set joint positions in ``reset_model`` without
        running ``mj_forward`` (window-close: the handle is reported 0.2 m off
        until the first step). Positions derive from ``qpos`` only, so this
        changes no physics.
        """
        u = self.env.unwrapped
        mujoco.mj_forward(u.model, u.data)
        obs = np.array(obs, dtype=np.float64, copy=True)
        if obs.shape == (39,):
            cur = u._get_curr_obs_combined_no_goal()
            obs[:18] = cur
            obs[18:36] = cur
            u._prev_obs = cur.copy()
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.env.unwrapped.seed(int(seed))
        obs, info = self.env.reset(seed=seed, options=options)
        obs = self._refresh(obs)
        self.episode_step = 0
        self._record(initial=True)
        return obs, info

    def step(self, action: Any):
        self._record()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_step += 1
        return obs, reward, terminated, truncated, info


def find_state_wrapper(env: Any) -> MetaWorldStateWrapper | None:
    """The :class:`MetaWorldStateWrapper` in ``env``'s wrapper chain, if any."""
    e = env
    while e is not None:
        if isinstance(e, MetaWorldStateWrapper):
            return e
        e = getattr(e, "env", None)
    return None


def _quat_of_body(data: Any, bid: int) -> np.ndarray:
    return np.array(data.xquat[bid], dtype=np.float64)


class RobotView:
    """``self.robot``: the Sawyer arm's end-effector and gripper."""

    def __init__(self, u: Any, state: MetaWorldStateWrapper) -> None:
        self._u = u
        self._data = u.data
        self._state = state
        m = u.model
        self._r = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "rightEndEffector")
        self._l = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "leftEndEffector")
        self._hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand")
        self._rclaw = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "rightclaw")
        self._lclaw = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "leftclaw")

    @property
    def ee_position(self) -> np.ndarray:
        x = self._data.site_xpos
        return (x[self._r] + x[self._l]) / 2.0

    @property
    def prev_ee_position(self) -> np.ndarray:
        return self._state.prev["ee"].copy()

    @property
    def init_ee_position(self) -> np.ndarray:
        return self._state.init["ee"].copy()

    @property
    def hand_position(self) -> np.ndarray:
        return self._data.xpos[self._hand].copy()

    @property
    def gripper_openness(self) -> float:
        x = self._data.xpos
        d = float(np.linalg.norm(x[self._rclaw] - x[self._lclaw]))
        return float(np.clip(d / 0.1, 0.0, 1.0))

    @property
    def left_finger_position(self) -> np.ndarray:
        return self._data.site_xpos[self._l].copy()

    @property
    def right_finger_position(self) -> np.ndarray:
        return self._data.site_xpos[self._r].copy()


class ObjectView:
    """The task object (``self.drawer``, ``self.button``, ...): position, orientation, joint."""

    def __init__(self, u: Any, state: MetaWorldStateWrapper, kind: str) -> None:
        self._u = u
        self._data = u.data
        self._state = state
        self._kind = kind
        m = u.model
        self._body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, _OBJECT_BODY[kind])
        jnt = int(m.body_jntadr[self._body])
        self._qadr = int(m.jnt_qposadr[jnt]) if jnt >= 0 else -1
        if kind == "door":
            self._handle_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")

    # the point the task measures -------------------------------------------------
    def _point(self) -> np.ndarray:
        return _object_point(self._u, self._kind)

    def _prev(self) -> np.ndarray:
        return self._state.prev["obj"].copy()

    def _init(self) -> np.ndarray:
        return self._state.init["obj"].copy()

    def _q(self) -> float:
        return float(self._data.qpos[self._qadr])

    # pose of the moving body -------------------------------------------------------
    @property
    def quaternion(self) -> np.ndarray:
        return _quat_of_body(self._data, self._body)


class DrawerView(ObjectView):
    handle_position = property(ObjectView._point)
    prev_handle_position = property(ObjectView._prev)
    init_handle_position = property(ObjectView._init)

    @property
    def position(self) -> np.ndarray:
        return self._data.xipos[self._body].copy()

    @property
    def opening(self) -> float:
        return -self._q()


class WindowView(ObjectView):
    handle_position = property(ObjectView._point)
    prev_handle_position = property(ObjectView._prev)
    init_handle_position = property(ObjectView._init)

    @property
    def position(self) -> np.ndarray:
        return self._data.xipos[self._body].copy()

    @property
    def slide(self) -> float:
        return self._q()


class ButtonView(ObjectView):
    position = property(ObjectView._point)
    prev_position = property(ObjectView._prev)
    init_position = property(ObjectView._init)

    @property
    def depth(self) -> float:
        return -self._q()


class PuckView(ObjectView):
    position = property(ObjectView._point)
    prev_position = property(ObjectView._prev)
    init_position = property(ObjectView._init)


class LockView(ObjectView):
    position = property(ObjectView._point)
    prev_position = property(ObjectView._prev)
    init_position = property(ObjectView._init)

    @property
    def angle(self) -> float:
        return self._q()


class DoorView(ObjectView):
    handle_position = property(ObjectView._point)
    prev_handle_position = property(ObjectView._prev)
    init_handle_position = property(ObjectView._init)

    @property
    def handle_quaternion(self) -> np.ndarray:
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, self._data.geom_xmat[self._handle_geom])
        return q

    @property
    def position(self) -> np.ndarray:
        return self._data.xpos[self._body].copy()

    @property
    def angle(self) -> float:
        return self._q()


class HandleView(ObjectView):
    position = property(ObjectView._point)
    prev_position = property(ObjectView._prev)
    init_position = property(ObjectView._init)

    @property
    def depth(self) -> float:
        return -self._q()


_VIEWS: dict[str, type[ObjectView]] = {
    "drawer": DrawerView,
    "window": WindowView,
    "button": ButtonView,
    "puck": PuckView,
    "lock": LockView,
    "door": DoorView,
    "handle": HandleView,
}


class EnvView:
    """The root ``Env`` of the description: ``self.robot``, the task object, ``self.goal_position``, ``self.dt``.

    Reward code may set its own attributes on it to keep state between steps.
    """

    def __init__(self, env: Any) -> None:
        state = find_state_wrapper(env)
        if state is None:
            raise TypeError(
                "view(env) needs an env made by MetaWorldAbstraction.make_env (its MetaWorldStateWrapper is missing)"
            )
        u = env.unwrapped
        self._u = u
        self._state = state
        self.robot = RobotView(u, state)
        kind = state.kind
        setattr(self, kind, _VIEWS[kind](u, state, kind))
        self.dt = float(u.dt)

    @property
    def goal_position(self) -> np.ndarray:
        return np.array(self._u._target_pos, dtype=np.float64)


def make_view(env: Any) -> EnvView:
    """The view of an env made by ``make_env``."""
    return EnvView(env)
