"""Fixtures for the training tests: real MuJoCo Hopper, real SB3, real run stores."""

from __future__ import annotations

import os

import pytest
from training_helpers import FAST_PPO, TASK, t2r_api


@pytest.fixture(scope="session")
def mujoco_available():
    from t2r_core.plugins import get_registry

    if "mujoco/hopper-move-forward" not in get_registry().tasks:
        pytest.skip("the t2r-mujoco adapter is not installed")
    if "sb3-ppo" not in get_registry().trainers:
        pytest.skip("the t2r-sb3 trainers are not installed")


@pytest.fixture(scope="session")
def ppo_run(tmp_path_factory, mujoco_available):
    """One short real PPO run with a generated (library) reward, a video and a report; shared by tests."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    runs = tmp_path_factory.mktemp("runs-ppo")
    api = t2r_api(runs, hyperparams=FAST_PPO, eval_every=2048, eval_episodes=3, video=True, video_every=4096)
    return api.run(TASK, steps=4096)
