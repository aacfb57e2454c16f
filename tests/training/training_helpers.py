"""Shared constants and helpers of the training tests (imported by conftest and the test modules)."""

from __future__ import annotations

from pathlib import Path

TASK = "mujoco/hopper-move-forward"

# Small but real PPO: 4 envs x 512 steps = 2048 transitions per update (the table's rollout size).
FAST_PPO = {"n_envs": 4}


def t2r_api(runs_dir: Path, **overrides):
    """A Text2Reward object on ``runs_dir``: offline `library` LLM, lexical retriever, no config file."""
    from t2r_core.api import Text2Reward
    from t2r_core.config import load_config

    cfg = load_config(None, environ={}, cwd=str(runs_dir),
                      overrides={"runs_dir": str(runs_dir), "llm": {"model": "library"},
                                 "retriever": {"name": "lexical"}})
    return Text2Reward(config=cfg, **overrides)
