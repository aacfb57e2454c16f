"""The abstraction never lies: every described attribute exists with its type and shape, and says the truth.

For each task, ``check_view(describe(task), view)`` must be empty after reset
and after steps, and the values must agree with MetaWorld's own accessors
(``tcp_center``, ``_get_pos_objects``, ``_target_pos``, the observation).
"""

from __future__ import annotations

import numpy as np
import pytest
from t2r_metaworld.tasks import TASK_TABLE

from t2r_core.abstraction import check_view, parse_description

NAMES = [t.name for t in TASK_TABLE]
OBJECT_ATTR = {t.name: t.obj for t in TASK_TABLE}


def _point_attr(obj) -> str:
    return "handle_position" if hasattr(type(obj), "handle_position") else "position"


@pytest.mark.parametrize("name", NAMES)
def test_view_matches_description_and_simulator(name, abstraction, envs):
    task, env, view = envs.get(name)
    desc = abstraction.describe(task)
    abst = parse_description(desc)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    obj = getattr(view, OBJECT_ATTR[name])
    point = _point_attr(obj)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        assert check_view(abst, view) == []
        # right after reset: previous = initial = current, and the observation agrees (window-close fix)
        np.testing.assert_allclose(view.robot.prev_ee_position, view.robot.ee_position)
        np.testing.assert_allclose(view.robot.init_ee_position, view.robot.ee_position)
        np.testing.assert_allclose(getattr(obj, point), obs[4:7], atol=1e-9)
        np.testing.assert_allclose(getattr(obj, "init_" + point), obs[4:7], atol=1e-9)
        init_ee = view.robot.ee_position
        init_point = getattr(obj, point)
        for _ in range(15):
            before_ee = view.robot.ee_position
            before_pt = getattr(obj, point)
            action = rng.uniform(-1, 1, 4).astype(np.float32)
            obs, _, _, _, _ = env.step(action)
            assert check_view(abst, view) == []
            np.testing.assert_allclose(view.robot.ee_position, u.tcp_center, atol=1e-12)
            np.testing.assert_allclose(view.robot.hand_position, obs[:3], atol=1e-9)
            assert view.robot.gripper_openness == pytest.approx(obs[3], abs=1e-9)
            assert 0.0 <= view.robot.gripper_openness <= 1.0
            np.testing.assert_allclose(getattr(obj, point), u._get_pos_objects(), atol=1e-12)
            np.testing.assert_allclose(getattr(obj, point), obs[4:7], atol=1e-9)
            np.testing.assert_allclose(view.robot.prev_ee_position, before_ee, atol=1e-12)
            np.testing.assert_allclose(getattr(obj, "prev_" + point), before_pt, atol=1e-12)
            np.testing.assert_allclose(view.robot.init_ee_position, init_ee, atol=1e-12)
            np.testing.assert_allclose(getattr(obj, "init_" + point), init_point, atol=1e-12)
            np.testing.assert_allclose(view.goal_position, u._target_pos, atol=1e-12)
            mid = (view.robot.left_finger_position + view.robot.right_finger_position) / 2
            np.testing.assert_allclose(mid, view.robot.ee_position, atol=1e-12)
            q = obj.quaternion
            assert q.shape == (4,) and np.linalg.norm(q) == pytest.approx(1.0, abs=1e-6)
    assert view.dt == pytest.approx(0.0125)


def test_positions_are_copies_that_reward_code_may_keep(envs):
    _, env, view = envs.get("button-press")
    env.reset(seed=0)
    kept = view.robot.ee_position
    kept_obj = view.button.position
    for _ in range(5):
        env.step(np.array([0.0, 1.0, 0.0, 1.0], dtype=np.float32))
    assert not np.allclose(kept, view.robot.ee_position)
    assert np.allclose(kept_obj, view.button.init_position)
    view.last_distance = 1.0  # reward code keeps its own state on self
    assert view.last_distance == 1.0


def test_joint_values_follow_the_task(abstraction, envs):
    """The joint attributes move the documented way when the scripted expert solves the task."""
    expect = {
        "drawer-open": ("drawer", "opening", +1),
        "drawer-close": ("drawer", "opening", -1),
        "window-open": ("window", "slide", +1),
        "window-close": ("window", "slide", -1),
        "button-press": ("button", "depth", +1),
        "door-unlock": ("lock", "angle", -1),
        "door-close": ("door", "angle", +1),
        "handle-press": ("handle", "depth", +1),
    }
    for name, (attr, joint, sign) in expect.items():
        task, env, view = envs.get(name)
        policy = abstraction.expert_policy(task)
        obs, _ = env.reset(seed=0)
        start = getattr(getattr(view, attr), joint)
        for _ in range(150):
            obs, *_ = env.step(policy(obs))
        end = getattr(getattr(view, attr), joint)
        assert sign * (end - start) > 0.05, (name, start, end)


def test_reset_seed_reproduces_the_goal(envs):
    _, env, view = envs.get("drawer-open")
    env.reset(seed=7)
    g1 = view.goal_position
    env.reset(seed=8)
    g2 = view.goal_position
    env.reset(seed=7)
    np.testing.assert_allclose(view.goal_position, g1)
    assert not np.allclose(g1, g2)


def test_view_needs_the_adapter_env(abstraction):
    import gymnasium as gym
    import metaworld  # noqa: F401

    bare = gym.make("Meta-World/MT1", env_name="reach-v3", seed=0, disable_env_checker=True)
    with pytest.raises(TypeError, match="make_env"):
        abstraction.view(bare)
    bare.close()
