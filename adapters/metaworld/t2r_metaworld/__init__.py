"""text2reward adapter for MetaWorld: the Sawyer arm's v3 tasks of the Text2Reward paper.

``MetaWorldAbstraction`` is the family's :class:`~t2r_core.protocols.EnvAbstraction`.
"""

from __future__ import annotations

from t2r_metaworld.abstraction import MetaWorldAbstraction, expert_reward_code
from t2r_metaworld.tasks import FAMILY, TASKS, task_info

__all__ = ["MetaWorldAbstraction", "expert_reward_code", "FAMILY", "TASKS", "task_info"]
__version__ = "0.1.0"
