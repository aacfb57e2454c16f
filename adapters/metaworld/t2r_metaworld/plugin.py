"""Entry point of the ``t2r-metaworld`` distribution: registers the ``metaworld`` family.

Importing this module imports neither metaworld nor mujoco.
"""

from __future__ import annotations

from t2r_core import hookimpl
from t2r_metaworld.abstraction import MetaWorldAbstraction


@hookimpl
def register_envs(register):
    """Register the MetaWorld family and its ten tasks."""
    register(MetaWorldAbstraction())
