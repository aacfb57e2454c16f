"""Scripted experts solve their tasks; expert rewards rank expert behaviour above random actions.

Rollouts are computed once per task and shared by the tests below. Rewards
are compiled by the core's reward runtime (``t2r_core.rewardfn``), exactly as
generated rewards are during training.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from t2r_metaworld import expert_reward_code
from t2r_metaworld.tasks import TASK_TABLE

NAMES = [t.name for t in TASK_TABLE]
EXPERT_SEEDS = (0, 1, 2)
RANDOM_SEEDS = (0, 1)
STEPS = 500


def _compile(code: str, description: str):
    try:
        from t2r_core.rewardfn import compile_reward
    except ImportError:  # pragma: no cover - the runtime is part of the core
        ns: dict = {}
        exec(code, ns)
        return ns["compute_dense_reward"]
    return compile_reward(code, abstraction=description)


@functools.cache
def _rollouts(name: str, abstraction, envs) -> dict:
    task, env, view = envs.get(name)
    reward = _compile(expert_reward_code(name), abstraction.describe(task))
    policy = abstraction.expert_policy(task)
    out: dict = {"expert_success": [], "expert_return": [], "random_return": [], "random_success": []}
    for kind, seeds in (("expert", EXPERT_SEEDS), ("random", RANDOM_SEEDS)):
        for seed in seeds:
            obs, _ = env.reset(seed=100 + seed)
            rng = np.random.default_rng(seed)
            ret, ok = 0.0, False
            for _ in range(STEPS):
                action = policy(obs) if kind == "expert" else rng.uniform(-1, 1, 4).astype(np.float32)
                obs, _, terminated, truncated, info = env.step(action)
                value = reward(view, action)
                r = float(value[0] if isinstance(value, tuple) else value)
                assert np.isfinite(r)
                ret += r
                ok = ok or abstraction.success(env, info)
                if terminated or truncated:
                    break
            out[f"{kind}_return"].append(ret)
            out[f"{kind}_success"].append(ok)
    return out



@pytest.fixture(scope="module")
def rollouts(abstraction, envs):
    return lambda name: _rollouts(name, abstraction, envs)


@pytest.mark.parametrize("name", NAMES)
def test_scripted_expert_succeeds_for_several_seeds(name, rollouts):
    res = rollouts(name)
    assert all(res["expert_success"]), res["expert_success"]


@pytest.mark.parametrize("name", NAMES)
def test_expert_reward_prefers_expert_over_random(name, rollouts):
    res = rollouts(name)
    expert = float(np.mean(res["expert_return"]))
    random = float(np.mean(res["random_return"]))
    assert expert > random, (expert, random)
    # not only on average: the worst expert episode beats the average random one
    assert min(res["expert_return"]) > random, res


def test_expert_policy_output(abstraction, envs):
    task, env, _ = envs.get("drawer-open")
    obs, _ = env.reset(seed=0)
    a = abstraction.expert_policy(task)(obs)
    assert a.shape == (4,) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1.0)


@pytest.mark.parametrize("name", NAMES)
def test_expert_reward_passes_the_static_checks(name, abstraction, task_by_name):
    """Each shipped reward only uses described attributes and allowed imports."""
    pytest.importorskip("t2r_core.rewardfn")
    from t2r_core.rewardfn import compile_reward

    compile_reward(expert_reward_code(name), abstraction=abstraction.describe(task_by_name[name]))
