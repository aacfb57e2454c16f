"""Run-time views: the ``self`` of reward code, read live from ``env.unwrapped.data``.

Arrays are read-only numpy views into MuJoCo's ``qpos``/``qvel``/``xpos``/
``xquat``/``xmat``/``geom_xpos`` buffers (MuJoCo updates them in place, so a
view made once stays correct after every reset and step). Scalars are
properties that index those buffers. The few values that are not a slice of a
buffer (the Hopper's 3-vector velocities, the Ant's foot tips, contacts) are
computed on access. No class uses ``__slots__``: reward code may keep its own
attributes on ``self``.

Body positions (``xpos``) are refreshed after every step by the tracker
wrapper that :meth:`MuJoCoLocomotion.make_env` installs (``mj_kinematics``);
without it they would lag ``qpos`` by one physics sub-step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["Joint", "HopperTorso", "HopperView", "AntTorso", "AntLeg", "AntView", "make_view", "ro"]

_TWO_PI = 2.0 * math.pi


def ro(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (the simulator's buffer stays writable)."""
    v = a.view()
    v.flags.writeable = False
    return v


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % _TWO_PI - math.pi


def _in_contact(data: Any, geoms: np.ndarray, other: int) -> bool:
    """True when any geom id in ``geoms`` touches geom ``other`` in the last collision pass."""
    n = data.ncon
    if n == 0:
        return False
    pairs = data.contact.geom[:n]
    a, b = pairs[:, 0], pairs[:, 1]
    return bool(np.any((np.isin(a, geoms) & (b == other)) | (np.isin(b, geoms) & (a == other))))


def hopper_healthy_test(env: Any) -> Any:
    """A fast copy of gymnasium Hopper's ``is_healthy`` (same ranges, read from the env)."""
    u = env.unwrapped
    qpos, qvel = u.data.qpos, u.data.qvel
    zlo, zhi = u._healthy_z_range
    alo, ahi = u._healthy_angle_range
    slo, shi = u._healthy_state_range

    def healthy() -> bool:
        q = qpos.tolist()
        if not (zlo < q[1] < zhi and alo < q[2] < ahi):
            return False
        return all(slo < x < shi for x in q[2:]) and all(slo < x < shi for x in qvel.tolist())

    return healthy


def ant_healthy_test(env: Any) -> Any:
    """A fast copy of gymnasium Ant's ``is_healthy`` (same z range, read from the env)."""
    u = env.unwrapped
    qpos, qvel = u.data.qpos, u.data.qvel
    zlo, zhi = u._healthy_z_range
    isfinite = math.isfinite

    def healthy() -> bool:
        q = qpos.tolist()
        return zlo <= q[2] <= zhi and all(map(isfinite, q)) and all(map(isfinite, qvel.tolist()))

    return healthy


class Joint:
    """A hinge joint: angle, angular velocity, limits."""

    def __init__(self, model: Any, data: Any, name: str) -> None:
        jid = model.joint(name).id
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._qa = int(model.jnt_qposadr[jid])
        self._va = int(model.jnt_dofadr[jid])
        self.range = ro(model.jnt_range[jid])

    @property
    def angle(self) -> float:
        return float(self._qpos[self._qa])

    @property
    def velocity(self) -> float:
        return float(self._qvel[self._va])

    def __repr__(self) -> str:
        return f"Joint(angle={self.angle:.3f}, velocity={self.velocity:.3f})"


# --------------------------------------------------------------------- Hopper
class HopperTorso:
    """The Hopper's torso. qpos = [rootx, rootz, rooty, thigh, leg, foot]."""

    def __init__(self, model: Any, data: Any) -> None:
        bid = model.body("torso").id
        self._qpos = data.qpos
        self._qvel = data.qvel
        self.position = ro(data.xpos[bid])
        self.quaternion = ro(data.xquat[bid])

    @property
    def velocity(self) -> np.ndarray:
        q = self._qvel
        return np.array((q[0], 0.0, q[1]))

    @property
    def angular_velocity(self) -> np.ndarray:
        return np.array((0.0, self._qvel[2], 0.0))

    @property
    def pitch(self) -> float:
        return (float(self._qpos[2]) + math.pi) % _TWO_PI - math.pi

    @property
    def pitch_unwrapped(self) -> float:
        return float(self._qpos[2])


class HopperRobot:
    """The Hopper: torso, three joints, foot."""

    def __init__(self, env: Any) -> None:
        u = env.unwrapped
        model, data = u.model, u.data
        self._env = u
        self._data = data
        self.torso = HopperTorso(model, data)
        self.thigh = Joint(model, data, "thigh_joint")
        self.leg = Joint(model, data, "leg_joint")
        self.foot = Joint(model, data, "foot_joint")
        self.joint_angles = ro(data.qpos[3:6])
        self.joint_velocities = ro(data.qvel[3:6])
        self._foot_geom = np.array([model.geom("foot_geom").id])
        self._floor = model.geom("floor").id
        self.foot_position = ro(data.geom_xpos[self._foot_geom[0]])
        self._healthy = hopper_healthy_test(env)

    @property
    def foot_contact(self) -> bool:
        return _in_contact(self._data, self._foot_geom, self._floor)

    @property
    def is_healthy(self) -> bool:
        return self._healthy()


class HopperView:
    """Root of the Hopper abstraction (class ``Env`` of the description)."""

    def __init__(self, env: Any) -> None:
        u = env.unwrapped
        self._data = u.data
        self.robot = HopperRobot(env)
        self.dt = float(u.dt)

    @property
    def time(self) -> float:
        return float(self._data.time)


# ------------------------------------------------------------------------ Ant
# (xml leg number, our name); the xml's own body names do not follow the +x-forward convention.
ANT_LEGS = (("1", "front_left"), ("4", "front_right"), ("2", "back_left"), ("3", "back_right"))


class AntTorso:
    """The Ant's torso: the free joint qpos[0:7], qvel[0:6]."""

    def __init__(self, model: Any, data: Any) -> None:
        bid = model.body("torso").id
        self._q = data.qpos
        self.position = ro(data.qpos[0:3])
        self.quaternion = ro(data.qpos[3:7])
        self.velocity = ro(data.qvel[0:3])
        self.angular_velocity = ro(data.qvel[3:6])
        self.rotation_matrix = ro(data.xmat[bid].reshape(3, 3))

    def _unit_quat(self) -> tuple[float, float, float, float]:
        # qpos quaternions are not exactly unit after a noisy reset; MuJoCo normalises them when it uses them
        w, x, y, z = (float(c) for c in self._q[3:7])
        n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
        return w / n, x / n, y / n, z / n

    @property
    def roll(self) -> float:
        w, x, y, z = self._unit_quat()
        return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))

    @property
    def pitch(self) -> float:
        w, x, y, z = self._unit_quat()
        return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))

    @property
    def yaw(self) -> float:
        w, x, y, z = self._unit_quat()
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    @property
    def up_z(self) -> float:
        w, x, y, z = self._q[3:7]
        n = w * w + x * x + y * y + z * z
        return float(1.0 - 2.0 * (x * x + y * y) / n)


class AntLeg:
    """One leg: hip and ankle joints, foot tip, ground contact."""

    def __init__(self, model: Any, data: Any, xml_id: str, floor: int) -> None:
        import mujoco

        self.hip = Joint(model, data, f"hip_{xml_id}")
        self.ankle = Joint(model, data, f"ankle_{xml_id}")
        # the lower segment is the body the ankle joint moves; its capsule's far end is the foot tip
        bid = int(model.jnt_bodyid[model.joint(f"ankle_{xml_id}").id])
        gid = int(model.body_geomadr[bid])
        half = float(model.geom_size[gid][1])
        local = np.zeros(3)
        mujoco.mju_rotVecQuat(local, np.array([0.0, 0.0, half]), model.geom_quat[gid])
        tip = model.geom_pos[gid] + local
        if np.linalg.norm(tip) < np.linalg.norm(model.geom_pos[gid] - local):
            tip = model.geom_pos[gid] - local
        self._tip_local = tip
        self._xpos = data.xpos[bid]
        self._xmat = data.xmat[bid].reshape(3, 3)
        self._data = data
        self._geoms = np.array([gid])
        self._floor = floor

    @property
    def foot_position(self) -> np.ndarray:
        return self._xpos + self._xmat @ self._tip_local

    @property
    def foot_contact(self) -> bool:
        return _in_contact(self._data, self._geoms, self._floor)


class AntRobot:
    """The Ant: torso and four legs named by position (front = +x, left = +y)."""

    def __init__(self, env: Any) -> None:
        u = env.unwrapped
        model, data = u.model, u.data
        self._env = u
        self.torso = AntTorso(model, data)
        floor = model.geom("floor").id
        for xml_id, name in ANT_LEGS:
            setattr(self, name, AntLeg(model, data, xml_id, floor))
        self.legs = [self.front_left, self.front_right, self.back_left, self.back_right]
        self.joint_angles = ro(data.qpos[7:15])
        self.joint_velocities = ro(data.qvel[6:14])
        self._healthy = ant_healthy_test(env)

    @property
    def is_healthy(self) -> bool:
        return self._healthy()


class AntView:
    """Root of the Ant abstraction (class ``Env`` of the description)."""

    def __init__(self, env: Any) -> None:
        u = env.unwrapped
        self._data = u.data
        self.robot = AntRobot(env)
        self.dt = float(u.dt)

    @property
    def time(self) -> float:
        return float(self._data.time)


def make_view(env: Any) -> HopperView | AntView:
    """The view for a Hopper or Ant env (decided by the model's bodies)."""
    model = env.unwrapped.model
    names = {model.body(i).name for i in range(model.nbody)}
    if "thigh" in names:
        return HopperView(env)
    if "aux_1" in names:
        return AntView(env)
    raise ValueError("not a gymnasium Hopper or Ant env")
