"""RewardWrapper on the real Hopper: env reward kept, terms, oracle, one live view, classified errors."""

from __future__ import annotations

import numpy as np
import pytest

from t2r_core.errors import RewardCodeError

TASK = "mujoco/hopper-move-forward"

TERMS_REWARD = """\
import numpy as np


def compute_dense_reward(self, action) -> float:
    forward = float(self.robot.torso.velocity[0])
    effort = -1e-3 * float(np.sum(np.square(action)))
    return forward + effort, {"forward": forward, "effort": effort}
"""

STATEFUL_REWARD = """\
def compute_dense_reward(self, action) -> float:
    x = float(self.robot.torso.position[0])
    if not hasattr(self, "last_x") or self.time < 1.5 * self.dt:
        self.last_x = x
        self.calls = 0
    self.calls = self.calls + 1
    progress = x - self.last_x
    self.last_x = x
    return progress
"""


@pytest.fixture(scope="module")
def hopper(mujoco_available):
    from t2r_core.plugins import get_registry

    return get_registry().task(TASK)


def _compile(code: str, **kw):
    from t2r_core.rewardfn import compile_reward

    return compile_reward(code, **kw)


def _expert(abstraction, spec) -> str:
    return next(e.code for e in abstraction.examples() if e.task_id == spec.id)


def test_generated_reward_replaces_env_reward_and_env_reward_is_kept(hopper):
    from t2r_core.wrapper import RewardWrapper

    spec, ab = hopper
    code = _expert(ab, spec)
    env = RewardWrapper(ab.make_env(spec, seed=3), ab, _compile(code))
    raw = ab.make_env(spec, seed=3)
    probe = _compile(code)
    raw_view = ab.view(raw)
    env.reset(seed=3)
    raw.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-1, 1, size=3)
        _, r, term, trunc, info = env.step(a)
        _, r_raw, term_raw, trunc_raw, _ = raw.step(a)
        assert info["env_reward"] == pytest.approx(float(r_raw))
        assert r == pytest.approx(probe(raw_view, a))  # the same reward on the same state
        assert r != pytest.approx(float(r_raw))  # ... and not the env's own
        assert (term, trunc) == (term_raw, trunc_raw)
        if term or trunc:
            break


def test_named_terms_go_to_info(hopper):
    from t2r_core.wrapper import RewardWrapper

    spec, ab = hopper
    env = RewardWrapper(ab.make_env(spec, seed=0), ab, _compile(TERMS_REWARD))
    env.reset(seed=0)
    _, r, *_, info = env.step(np.zeros(3))
    assert set(info["reward_terms"]) == {"forward", "effort"}
    assert r == pytest.approx(sum(info["reward_terms"].values()))


@pytest.mark.parametrize("reward", [None, "oracle"])
def test_oracle_keeps_env_reward(hopper, reward):
    from t2r_core.wrapper import RewardWrapper

    spec, ab = hopper
    env = RewardWrapper(ab.make_env(spec, seed=0), ab, reward)
    env.reset(seed=0)
    _, r, *_, info = env.step(np.zeros(3))
    assert r == info["env_reward"]
    assert "reward_terms" not in info


def test_one_view_per_env_keeps_reward_state_across_steps_and_resets(hopper):
    from t2r_core.wrapper import RewardWrapper

    spec, ab = hopper
    env = RewardWrapper(ab.make_env(spec, seed=1), ab, _compile(STATEFUL_REWARD))
    view = env.view
    env.reset(seed=1)
    x0 = float(view.robot.torso.position[0])
    for _ in range(5):
        env.step(np.full(3, 0.5))
    assert env.view is view
    assert view.calls == 5  # state the reward keeps on `self` survives between steps
    assert view.last_x == pytest.approx(float(view.robot.torso.position[0]))
    assert view.last_x != pytest.approx(x0)
    env.reset(seed=2)
    env.step(np.zeros(3))
    assert env.view is view and view.calls == 1  # the reward saw the new episode


@pytest.mark.parametrize(
    "body, error_type",
    [
        ("return float(self.robot.torso.velocty[0])", "attribute_hallucination"),
        ("return 1.0 / (self.time - self.time)", "runtime_error"),
        ("return float('nan')", "non_finite"),
        ("return np.zeros(3)", "syntax_or_shape"),
    ],
)
def test_reward_failure_during_steps_is_a_classified_error(hopper, body, error_type):
    from t2r_core.wrapper import RewardWrapper

    spec, ab = hopper
    code = f"import numpy as np\n\n\ndef compute_dense_reward(self, action) -> float:\n    {body}\n"
    env = RewardWrapper(ab.make_env(spec, seed=0), ab, _compile(code, abstraction=None))
    env.reset(seed=0)
    with pytest.raises(RewardCodeError) as info:
        env.step(np.zeros(3))
    assert info.value.error_type == error_type


def test_plain_python_callable_errors_are_classified_too(hopper):
    from t2r_core.wrapper import RewardWrapper

    spec, ab = hopper

    def bad(view, action):
        return view.robot.no_such_thing

    env = RewardWrapper(ab.make_env(spec, seed=0), ab, bad)
    env.reset(seed=0)
    with pytest.raises(RewardCodeError) as info:
        env.step(np.zeros(3))
    assert info.value.error_type == "attribute_hallucination"
    assert "during training" in info.value.message


def test_batched_reward_is_a_vector_and_env_reward_is_kept():
    """A batched family (one env object steps N sub-envs): the reward is one value per sub-env."""
    import gymnasium as gym

    from t2r_core.wrapper import RewardWrapper

    class FourPoints(gym.Env):
        """Four points on a line; the action moves each of them."""

        observation_space = gym.spaces.Box(-10, 10, (4,))
        action_space = gym.spaces.Box(-1, 1, (4,))

        def reset(self, *, seed=None, options=None):
            self.x = np.zeros(4)
            return self.x.copy(), {}

        def step(self, action):
            self.x = self.x + action
            return self.x.copy(), -np.abs(self.x), False, False, {}

    class View:
        def __init__(self, env):
            self._env = env

        @property
        def positions(self):
            return self._env.x

    class Family:
        def view(self, env):
            return View(env)

    code = "import torch\n\n\ndef compute_dense_reward(self, action):\n    return -(self.positions - 1.0) ** 2\n"
    env = RewardWrapper(FourPoints(), Family(), _compile(code, batched=True))
    assert env.batched
    env.reset()
    _, r, *_, info = env.step(np.array([1.0, 0.0, -1.0, 2.0]))
    assert np.allclose(r, [0.0, -1.0, -4.0, -1.0])
    assert np.allclose(info["env_reward"], [-1.0, 0.0, -1.0, -2.0])
