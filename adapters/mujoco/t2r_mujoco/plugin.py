"""Entry point of the ``t2r-mujoco`` distribution (group ``text2reward``)."""

from __future__ import annotations

from typing import Any

from t2r_core import hookimpl


@hookimpl
def register_envs(register: Any) -> None:
    """Register the ``mujoco`` family (Hopper and Ant tasks)."""
    from t2r_mujoco.abstraction import MuJoCoLocomotion

    register(MuJoCoLocomotion())
