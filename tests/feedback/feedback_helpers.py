"""Shared constants and helpers of the feedback tests (pendulum example plugin, replay LLM sessions)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

TASK = "pendulum/swing-up"
# a few hundred real PPO steps: enough for curves, checkpoints and term statistics, quick on 2 busy cores
FAST_PPO = {"n_envs": 1, "n_steps": 128, "batch_size": 64, "n_epochs": 2}
STEPS = 256

REWARD_1 = """\
import numpy as np


def compute_dense_reward(self, action) -> float:
    w_velocity = 0.1
    angle = self.pendulum.angle
    velocity = self.pendulum.angular_velocity
    upright = float(np.cos(angle))
    torque_cost = 0.001 * float(np.sum(np.square(action)))
    # a bonus whose threshold can never be reached (cos <= 1): it stays constant
    balance_bonus = 1.0 if upright > 1.0 else 0.0
    reward = upright - w_velocity * abs(velocity) - torque_cost + balance_bonus
    return reward
"""

REWARD_2 = """\
import numpy as np


def compute_dense_reward(self, action) -> float:
    angle = self.pendulum.angle
    velocity = self.pendulum.angular_velocity
    upright = float(np.cos(angle))
    hold_bonus = 1.0 if upright > 0.95 else 0.0
    spin = 0.1 * velocity ** 2
    return upright + hold_bonus - spin, {"upright": upright, "hold_bonus": hold_bonus, "spin": spin}
"""

# passes validation (16 probe states) but divides by zero once an env has seen 100 steps
BREAKS_IN_TRAINING = """\
import numpy as np


def compute_dense_reward(self, action) -> float:
    self.calls = self.calls + 1 if hasattr(self, "calls") else 1
    if self.calls > 100:
        return 1.0 / (self.calls - self.calls)
    return float(np.cos(self.pendulum.angle))
"""


def reply(code: str) -> str:
    return f"Here is the reward function.\n\n```python\n{code}```\n"


def write_session(path: Path, codes: list[str]) -> Path:
    """A replay session: one reply per LLM call, in order (entries without a prompt match any request)."""
    path.write_text(json.dumps([{"reply": reply(c)} for c in codes], indent=1))
    return path


def write_config(directory: Path, session: Path, **trainer) -> Path:
    """``t2r.toml`` in ``directory``: replay LLM, lexical retriever without few-shot, tiny PPO, no video."""
    tr = {"name": "sb3-ppo", "total_steps": STEPS, "eval_every": 128, "eval_episodes": 1, "video": False,
          "seeds": [0], **trainer}
    lines = ['runs_dir = "runs"', "[llm]", 'model = "replay"', f'replay = "{session}"', "[retriever]",
             'name = "lexical"', "k = 0", "[trainer]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in tr.items()]
    lines += ["[trainer.hyperparams]"] + [f"{k} = {json.dumps(v)}" for k, v in FAST_PPO.items()]
    p = directory / "t2r.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def api(tmp_path: Path, session: Path, **overrides):
    """A Text2Reward object on ``tmp_path/runs`` replaying ``session``."""
    from t2r_core.api import Text2Reward
    from t2r_core.config import load_config

    cfg = load_config(None, environ={}, cwd=str(tmp_path), overrides={
        "runs_dir": str(tmp_path / "runs"),
        "llm": {"model": "replay", "replay": str(session)},
        "retriever": {"name": "lexical", "k": 0},
        "trainer": {"name": "sb3-ppo", "total_steps": STEPS, "eval_every": 128, "eval_episodes": 1,
                    "video": False, "seeds": [0], "hyperparams": FAST_PPO},
    })
    return Text2Reward(config=cfg, **overrides)


def tree_hashes(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in d.rglob("*") if p.is_file()}
