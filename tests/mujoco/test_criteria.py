"""Success criteria on constructed state sequences: they fire for the behaviour and not for
standing still, falling, or near misses. Synthetic State sequences drive the criteria directly;
set_state sequences drive them through the real env's tracker wrapper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from t2r_mujoco.tracker import LieDown, MoveForward, State, TrackerWrapper, count_swings, make_criterion


def run(criterion, states):
    criterion.reset(states[0])
    return [criterion.update(s) for s in states[1:]]


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------------ move forward
def test_move_forward_fires_at_time_limit_when_far_and_healthy():
    c = make_criterion("hopper-move-forward")
    d = c.distance
    xs = np.linspace(0.0, d + 0.5, 201)
    states = [State(x=x, z=1.2, final=(i == 200)) for i, x in enumerate(xs)]
    out = run(c, states)
    assert out[-1] and not any(out[:-1])


@pytest.mark.parametrize(
    "case",
    ["standing", "short", "fell_at_end", "lunge_then_fall"],
)
def test_move_forward_rejects(case):
    c = make_criterion("hopper-move-forward")
    d = c.distance
    n = 200
    if case == "standing":
        states = [State(x=0.01, z=1.25, final=(i == n)) for i in range(n + 1)]
    elif case == "short":
        states = [State(x=(d - 0.05) * i / n, z=1.2, final=(i == n)) for i in range(n + 1)]
    elif case == "fell_at_end":
        states = [State(x=(d + 1) * i / n, z=1.2, healthy=i < n, final=(i == n)) for i in range(n + 1)]
    else:  # far ahead, but the episode ends by a fall (termination), never by the time limit
        states = [State(x=(d + 1) * i / 120, z=1.2, healthy=i < 120) for i in range(121)]
    assert not any(run(c, states))


def test_move_forward_is_relative_to_the_start():
    c = MoveForward(1.0)
    states = [State(x=5.0)] + [State(x=5.5, final=True)]
    assert not any(run(c, states))


# ------------------------------------------------------------------------- flips
def rotation_states(total, n=120, z=1.0, z_end=None):
    """Pitch going 0 -> total over n steps (fed wrapped, as the sensor reports it)."""
    out = []
    for i in range(n + 1):
        zi = z if (z_end is None or i < n * 0.8) else z_end
        out.append(State(pitch=wrap(total * i / n), z=zi))
    for _ in range(20):  # hold the final pose
        out.append(State(pitch=wrap(total), z=z if z_end is None else z_end))
    return out


def test_front_flip_fires_after_full_forward_turn():
    out = run(make_criterion("hopper-front-flip"), rotation_states(2 * math.pi + 0.2))
    assert any(out)
    first = out.index(True)
    assert first >= 110  # not before the rotation is complete


def test_back_flip_fires_after_full_backward_turn():
    assert any(run(make_criterion("hopper-back-flip"), rotation_states(-(2 * math.pi + 0.2))))


@pytest.mark.parametrize(
    "task,states",
    [
        ("hopper-front-flip", [State(pitch=0.01 * math.sin(i), z=1.25) for i in range(200)]),  # standing
        ("hopper-front-flip", rotation_states(math.pi / 2, z=1.0, z_end=0.2)),  # falls forward
        ("hopper-back-flip", rotation_states(-math.pi / 2, z=1.0, z_end=0.2)),  # falls backward
        ("hopper-front-flip", rotation_states(1.9 * math.pi)),  # almost a flip
        ("hopper-front-flip", rotation_states(-(2 * math.pi + 0.2))),  # a back flip is not a front flip
        ("hopper-back-flip", rotation_states(2 * math.pi + 0.2)),  # and vice versa
        ("hopper-front-flip", rotation_states(2 * math.pi, z=0.3)),  # rolls over on the ground
        ("hopper-front-flip", [State(pitch=wrap(3.0 * math.sin(i / 10)), z=1.0) for i in range(300)]),  # rocking
    ],
)
def test_flip_rejects(task, states):
    assert not any(run(make_criterion(task), states))


def test_flip_then_upright_later_counts():
    # completes the turn while low, stands up upright afterwards
    states = rotation_states(2 * math.pi, z=0.5) + [State(pitch=0.0, z=1.0)] * 3
    assert any(run(make_criterion("hopper-front-flip"), states))


# ---------------------------------------------------------------------- wave leg
def wave_states(amp=0.1, freq=1.0, n=120, drift_per_step=0.0, up_z=1.0, dt=0.05, base=0.2, bob=0.0):
    return [
        State(
            x=drift_per_step * i,
            y=0.0,
            z=0.55 + bob * math.sin(2 * math.pi * 1.3 * i * dt),
            up_z=up_z if (up_z >= 1.0 or i % 30) else 0.6,  # with up_z < 1 the Ant tips over now and then
            foot_z=base + amp * math.sin(2 * math.pi * freq * i * dt),
        )
        for i in range(n)
    ]


def test_wave_leg_fires_for_oscillating_front_right_foot():
    out = run(make_criterion("ant-wave-leg"), wave_states())
    assert any(out) and not any(out[:30])


@pytest.mark.parametrize(
    "states",
    [
        wave_states(amp=0.0),  # standing still
        wave_states(amp=0.02),  # jitter
        wave_states(drift_per_step=0.02),  # walks away while waving
        wave_states(up_z=-1.0),  # on its back, legs in the air
        [State(foot_z=0.09 + (0.25 if i > 20 else 0.0)) for i in range(120)],  # lifts once and holds
        wave_states(freq=0.1),  # one slow lift in 2 s is not a wave
        wave_states(bob=0.1),  # the whole body bounces (torso height varies by 0.2 m)
        wave_states(base=0.1, amp=0.06),  # the foot shuffles near the ground, never lifted to 0.2 m
        wave_states(up_z=0.95),  # tips over every 1.5 s
    ],
)
def test_wave_leg_rejects(states):
    assert not any(run(make_criterion("ant-wave-leg"), states))


def test_count_swings():
    assert count_swings([0, 1, 0, 1, 0], 0.5) == 3
    assert count_swings([0, 0.1, 0, 0.1], 0.5) == 0
    assert count_swings([0, 1, 1, 1], 0.5) == 0
    assert count_swings([], 0.5) == 0


# ---------------------------------------------------------------------- lie down
def test_lie_down_fires_when_low_still_and_level_for_a_while():
    c = make_criterion("ant-lie-down")
    states = [State(z=0.6 - 0.01 * i) for i in range(24)] + [State(z=0.37)] * 30
    out = run(c, states)
    # z drops below 0.40 at state 21; it must stay there for `hold` states (21..30)
    first_low = next(i for i, s in enumerate(states) if s.z < c.max_z)
    assert out.index(True) == first_low + c.hold - 2


@pytest.mark.parametrize(
    "states",
    [
        [State(z=0.62)] * 60,  # standing still
        [State(z=0.3, up_z=-1.0)] * 60,  # fell over on its back
        [State(z=0.37, speed=0.5)] * 60,  # low but crawling
        ([State(z=0.37)] * 5 + [State(z=0.6)] * 2) * 10,  # bobbing: never low for long
    ],
)
def test_lie_down_rejects(states):
    assert not any(run(make_criterion("ant-lie-down"), states))


def test_lie_down_hold_resets():
    c = LieDown(max_z=0.4, max_speed=0.1, min_up=0.9, hold=3)
    out = run(c, [State(z=0.5), State(z=0.3), State(z=0.3), State(z=0.5), State(z=0.3), State(z=0.3), State(z=0.3)])
    assert out == [False, False, False, False, False, True]


# ------------------------------------------------------- through the real env (set_state)
def _tracker(env) -> TrackerWrapper:
    assert isinstance(env, TrackerWrapper)
    return env


def test_front_flip_on_the_simulator_state(ab, tasks):
    env = ab.make_env(tasks["hopper-front-flip"], seed=0)
    tr, u = _tracker(env), env.unwrapped
    env.reset(seed=0)
    q0, v0 = u.data.qpos.copy(), u.data.qvel.copy()
    got = []
    for i in range(1, 101):
        q = q0.copy()
        q[1] = 1.0 + 0.3 * math.sin(math.pi * i / 100)  # jump up and land
        q[2] = (2 * math.pi + 0.1) * i / 100
        u.set_state(q, v0)
        got.append(tr.observe())
    assert any(got) and not any(got[:95])
    assert tr.criterion.metrics()["rotation"] == pytest.approx(2 * math.pi + 0.1 - q0[2], abs=1e-9)
    # the same motion backwards does not count as a front flip
    env.reset(seed=0)
    got = []
    for i in range(1, 101):
        q = q0.copy()
        q[1], q[2] = 1.0, -(2 * math.pi + 0.1) * i / 100
        u.set_state(q, v0)
        got.append(tr.observe())
    assert not any(got)
    env.close()


def test_wave_leg_on_the_simulator_state(ab, tasks):
    env = ab.make_env(tasks["ant-wave-leg"], seed=0)
    tr, u = _tracker(env), env.unwrapped
    env.reset(seed=0)
    base = u.data.qpos.copy()
    base[3:7] = [1, 0, 0, 0]
    fr_ankle = u.model.joint("ankle_4").qposadr[0]  # the +x, -y leg
    fl_ankle = u.model.joint("ankle_1").qposadr[0]  # the +x, +y leg
    for adr, expect in ((fr_ankle, True), (fl_ankle, False)):
        u.set_state(base, np.zeros(u.model.nv))
        tr.reset_tracker()
        got = []
        for i in range(80):
            q = base.copy()
            q[adr] = 0.87 + 0.35 * math.sin(2 * math.pi * i * u.dt)
            u.set_state(q, np.zeros(u.model.nv))
            got.append(tr.observe())
        assert any(got) is expect, adr
    env.close()


def test_lie_down_on_the_simulator(ab, tasks):
    env = ab.make_env(tasks["ant-lie-down"], seed=0)
    lower = np.array([0, -1, 0, -1, 0, 1, 0, 1.0])  # relax every ankle towards 30 degrees
    stand = -lower  # push every foot down
    results = {}
    for name, action in (("lower", lower), ("stand", stand)):
        env.reset(seed=1)
        ok = False
        for _ in range(200):
            _, _, _, _, info = env.step(action)
            ok = ok or ab.success(env, info)
        results[name] = ok
    assert results == {"lower": True, "stand": False}
    env.close()


def test_hopper_move_forward_standing_still_fails(ab, tasks):
    env = ab.make_env(tasks["hopper-move-forward"], seed=0)
    ok = False
    for _ in range(200):
        _, _, term, trunc, info = env.step(np.zeros(3))
        ok = ok or ab.success(env, info)
        if term or trunc:
            break
    assert not ok and info["episode_success"] is False
    env.close()


def test_wave_leg_on_the_simulator_with_a_scripted_wave(ab, tasks):
    """A scripted Ant that shifts its weight off the front-right leg (hips) and pumps that leg's ankle
    waves by the criterion; the same posture with the leg held still does not."""
    env = ab.make_env(tasks["ant-wave-leg"], seed=0)
    results = {}
    for name, wave in (("wave", 0.7), ("hold", 0.0)):
        env.reset(seed=1)
        ok = False
        for i in range(200):
            # action order: front_right hip, ankle, front_left hip, ankle, back_left hip, ankle, back_right hip, ankle
            a = np.array([0.0, -0.3 + wave * math.sin(2 * math.pi * i * 0.05), -1.0, 1.0, 0.0, -1.0, 1.0, -1.0])
            _, _, _, _, info = env.step(a)
            ok = ok or ab.success(env, info)
        results[name] = ok
    assert results == {"wave": True, "hold": False}
    env.close()
