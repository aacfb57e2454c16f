"""The abstraction never lies: every described attribute exists on the view, typed and shaped
as described, after reset and after steps, and its value is the simulator's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from t2r_core.abstraction import check_view, parse_description

TASK_NAMES = [
    "hopper-move-forward",
    "hopper-front-flip",
    "hopper-back-flip",
    "ant-move-forward",
    "ant-wave-leg",
    "ant-lie-down",
]


@pytest.mark.parametrize("name", TASK_NAMES)
def test_view_matches_description_after_reset_and_steps(ab, tasks, name):
    task = tasks[name]
    text = ab.describe(task)
    abst = parse_description(text)
    assert abst.root == "Env"
    env = ab.make_env(task, seed=3)
    view = ab.view(env)
    assert check_view(text, view) == []
    rng = np.random.default_rng(0)
    for episode in range(2):
        env.reset(seed=10 + episode)
        assert check_view(text, view) == []
        for t in range(60):
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            if t % 20 == 0:
                assert check_view(text, view) == [], (episode, t)
            if term or trunc:
                break
        assert check_view(text, view) == []
    env.close()


def _hopper_values(view, env):
    u = env.unwrapped
    q, v = u.data.qpos, u.data.qvel
    t = view.robot.torso
    np.testing.assert_allclose(t.position, [q[0], 0.0, q[1]], atol=1e-12)
    assert t.position[0] == q[0]
    np.testing.assert_allclose(t.velocity, [v[0], 0.0, v[1]])
    np.testing.assert_allclose(t.angular_velocity, [0.0, v[2], 0.0])
    assert t.pitch_unwrapped == q[2]
    assert -math.pi <= t.pitch < math.pi
    assert math.isclose(math.cos(t.pitch), math.cos(q[2]), abs_tol=1e-12)
    assert math.isclose(math.sin(t.pitch), math.sin(q[2]), abs_tol=1e-12)
    # the quaternion is the torso's rotation about y by the pitch
    rot = Rotation.from_quat(np.r_[t.quaternion[1:], t.quaternion[0]])
    np.testing.assert_allclose(rot.as_rotvec(), [0.0, t.pitch, 0.0], atol=1e-9)
    np.testing.assert_array_equal(view.robot.joint_angles, q[3:6])
    np.testing.assert_array_equal(view.robot.joint_velocities, v[3:6])
    for i, j in enumerate((view.robot.thigh, view.robot.leg, view.robot.foot)):
        assert j.angle == q[3 + i] and j.velocity == v[3 + i]
        np.testing.assert_array_equal(j.range, u.model.jnt_range[3 + i])
    assert view.robot.is_healthy == u.is_healthy
    assert view.dt == u.dt and view.time == u.data.time
    np.testing.assert_array_equal(view.robot.foot_position, u.data.geom_xpos[u.model.geom("foot_geom").id])


def _contacts(u, geom: int) -> bool:
    floor = u.model.geom("floor").id
    for i in range(u.data.ncon):
        c = u.data.contact[i]
        if {int(c.geom1), int(c.geom2)} == {geom, floor}:
            return True
    return False


def _ant_values(view, env):
    u = env.unwrapped
    m, d = u.model, u.data
    q, v = d.qpos, d.qvel
    t = view.robot.torso
    np.testing.assert_array_equal(t.position, q[0:3])
    assert t.position[0] == q[0]
    np.testing.assert_array_equal(t.quaternion, q[3:7])
    np.testing.assert_array_equal(t.velocity, v[0:3])
    np.testing.assert_array_equal(t.angular_velocity, v[3:6])
    R = Rotation.from_quat(np.r_[q[4:7], q[3]])
    np.testing.assert_allclose(t.rotation_matrix, R.as_matrix(), atol=1e-9)
    yaw, pitch, roll = R.as_euler("ZYX")
    assert math.isclose(t.roll, roll, abs_tol=1e-7)
    assert math.isclose(t.pitch, pitch, abs_tol=1e-7)
    assert math.isclose(t.yaw, yaw, abs_tol=1e-7)
    assert math.isclose(t.up_z, R.as_matrix()[2, 2], abs_tol=1e-9)
    np.testing.assert_array_equal(view.robot.joint_angles, q[7:15])
    np.testing.assert_array_equal(view.robot.joint_velocities, v[6:14])
    # legs by position in the torso frame: front = +x, left = +y
    expected = {"front_left": (1, 1), "front_right": (1, -1), "back_left": (-1, 1), "back_right": (-1, -1)}
    assert view.robot.legs == [view.robot.front_left, view.robot.front_right, view.robot.back_left,
                               view.robot.back_right]
    for name, (sx, sy) in expected.items():
        leg = getattr(view.robot, name)
        hip_j = m.joint(next(n for n in (f"hip_{k}" for k in "1234") if m.joint(n).qposadr[0] == leg.hip._qa)).id
        hip_body = m.jnt_bodyid[hip_j]
        local = R.inv().apply(d.xpos[hip_body] - q[0:3])
        assert np.sign(local[0]) == sx and np.sign(local[1]) == sy, name
        assert leg.hip.angle == q[leg.hip._qa] and leg.ankle.velocity == v[leg.ankle._va]
        # the foot tip is the far end of the lower segment's capsule
        ank_body = m.jnt_bodyid[m.joint(f"ankle_{m.joint(hip_j).name[-1]}").id]
        gid = m.body_geomadr[ank_body]
        axis = d.geom_xmat[gid].reshape(3, 3)[:, 2] * m.geom_size[gid][1]
        ends = [d.geom_xpos[gid] + axis, d.geom_xpos[gid] - axis]
        far = max(ends, key=lambda e: np.linalg.norm(e - d.xpos[ank_body]))
        np.testing.assert_allclose(leg.foot_position, far, atol=1e-9)
        assert leg.foot_contact == _contacts(u, gid)
    assert view.robot.is_healthy == u.is_healthy
    assert view.dt == u.dt and view.time == d.time


@pytest.mark.parametrize("name", ["hopper-front-flip", "ant-wave-leg"])
def test_view_values_are_the_simulators(ab, tasks, name):
    task = tasks[name]
    env = ab.make_env(task, seed=1)
    view = ab.view(env)
    check = _hopper_values if name.startswith("hopper") else _ant_values
    rng = np.random.default_rng(1)
    check(view, env)
    seen_contact = False
    for _ in range(120):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        check(view, env)
        if name.startswith("hopper"):
            seen_contact |= view.robot.foot_contact
        else:
            seen_contact |= any(leg.foot_contact for leg in view.robot.legs)
    assert seen_contact
    env.reset(seed=5)
    check(view, env)
    assert view.time == 0.0
    env.close()


def test_hopper_pitch_unwrapped_counts_full_turns(ab, tasks):
    env = ab.make_env(tasks["hopper-front-flip"], seed=0)
    view = ab.view(env)
    u = env.unwrapped
    qpos, qvel = u.data.qpos.copy(), u.data.qvel.copy()
    qpos[2] = 2 * math.pi + 0.1
    u.set_state(qpos, qvel)
    assert math.isclose(view.robot.torso.pitch_unwrapped, 2 * math.pi + 0.1)
    assert math.isclose(view.robot.torso.pitch, 0.1, abs_tol=1e-12)
    qpos[2] = -math.pi - 0.1
    u.set_state(qpos, qvel)
    assert math.isclose(view.robot.torso.pitch, math.pi - 0.1, abs_tol=1e-12)
    env.close()


@pytest.mark.parametrize("name", ["hopper-move-forward", "ant-move-forward"])
def test_views_are_live_read_only_and_accept_own_attributes(ab, tasks, name):
    env = ab.make_env(tasks[name], seed=0)
    view = ab.view(env)
    pos = view.robot.torso.position
    before = float(pos[0])
    for _ in range(5):
        env.step(np.ones(env.action_space.shape))
    assert pos[0] != before  # the same array object follows the simulator, no copy per step
    assert pos[0] == env.unwrapped.data.qpos[0]
    with pytest.raises(ValueError):
        pos[0] = 1.0
    with pytest.raises(ValueError):
        view.robot.joint_angles[0] = 0.0
    # reward code keeps its own state on self and on nested objects
    view.last_position = pos.copy()
    view.robot.torso.counter = 3
    assert view.last_position[0] == pos[0] and view.robot.torso.counter == 3
    env.close()


def test_description_mentions_action_and_all_legs(ab, tasks):
    hop = ab.describe(tasks["hopper-move-forward"])
    ant = ab.describe(tasks["ant-wave-leg"])
    assert "shape (3,)" in hop and "shape (8,)" in ant
    a = parse_description(ant)
    for leg in ("front_left", "front_right", "back_left", "back_right"):
        assert leg in a.classes["Ant"].attrs
    h = parse_description(hop)
    assert {"thigh", "leg", "foot"} <= set(h.classes["Hopper"].attrs)
    assert {"pitch", "quaternion", "angular_velocity", "velocity", "position"} <= set(h.classes["Torso"].attrs)
    assert {"roll", "pitch", "yaw", "up_z"} <= set(a.classes["Torso"].attrs)


def test_rgb_rendering(ab, tasks):
    env = ab.make_env(tasks["hopper-move-forward"], seed=0, render_mode="rgb_array")
    env.step(np.zeros(3))
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    env.close()


@pytest.mark.parametrize("name", ["hopper-front-flip", "ant-lie-down"])
def test_is_healthy_is_gymnasiums_test(ab, tasks, name):
    env = ab.make_env(tasks[name], seed=0)
    view = ab.view(env)
    u = env.unwrapped
    q0, v0 = u.data.qpos.copy(), u.data.qvel.copy()
    hopper = name.startswith("hopper")
    edits = (
        [(1, 0.69, None), (1, 0.71, None), (2, 0.21, None), (2, -0.19, None), (4, 101.0, None), (None, None, 150.0)]
        if hopper
        else [(2, 0.19, None), (2, 0.2, None), (2, 1.01, None), (7, np.inf, None), (None, None, np.nan)]
    )
    for qi, qv, vv in edits:
        q, v = q0.copy(), v0.copy()
        if qi is not None:
            q[qi] = qv
        if vv is not None:
            v[-1] = vv
        u.data.qpos[:] = q
        u.data.qvel[:] = v
        assert view.robot.is_healthy == bool(u.is_healthy), (qi, qv, vv)
    env.close()
