"""Fixtures of the feedback tests: the example pendulum plugin and real SB3 training."""

from __future__ import annotations

import pytest


@pytest.fixture
def pendulum(with_example_plugin):
    """The registry with the example pendulum plugin (real entry points) and the SB3 trainers."""
    reg = with_example_plugin
    if "pendulum/swing-up" not in reg.tasks:
        pytest.skip("the example pendulum plugin did not register")
    if "sb3-ppo" not in reg.trainers:
        pytest.skip("the t2r-sb3 trainers are not installed")
    return reg
