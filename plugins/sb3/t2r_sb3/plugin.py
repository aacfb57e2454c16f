"""Entry point of the ``t2r-sb3`` distribution (group ``text2reward``)."""

from __future__ import annotations

from typing import Any

from t2r_core import hookimpl


@hookimpl
def register_trainers(register: Any) -> None:
    """Register ``sb3-ppo`` and ``sb3-sac``."""

    def ppo() -> Any:
        from t2r_sb3.trainers import SB3Trainer

        return SB3Trainer("sb3-ppo")

    def sac() -> Any:
        from t2r_sb3.trainers import SB3Trainer

        return SB3Trainer("sb3-sac")

    register("sb3-ppo", ppo, description="stable-baselines3 PPO (on-policy; paper's MuJoCo table)")
    register("sb3-sac", sac, description="stable-baselines3 SAC (off-policy; paper's MetaWorld table)")
