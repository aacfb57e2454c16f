"""Fixtures of the MuJoCo adapter tests (real gymnasium/MuJoCo envs, no mocks)."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")


@pytest.fixture(scope="session")
def ab():
    from t2r_mujoco.abstraction import MuJoCoLocomotion

    return MuJoCoLocomotion()


@pytest.fixture(scope="session")
def tasks(ab):
    return {t.name: t for t in ab.tasks()}
