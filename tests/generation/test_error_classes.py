"""Every error class of ERROR_TYPES, end to end, with a message a person or an LLM can act on."""

from __future__ import annotations

import pytest

from t2r_core.errors import RewardCodeError
from t2r_core.extract import extract_code
from t2r_core.generation import validate
from t2r_core.protocols import ERROR_TYPES


def fn(lines: str, imports: str = "import numpy as np") -> str:
    inner = "\n".join("    " + ln for ln in lines.strip().splitlines())
    return f"{imports}\n\ndef compute_dense_reward(self, action) -> float:\n{inner}\n"


CASES = {
    "syntax_or_shape": [
        (fn("return (1.0"), ["syntax error", "line"]),
        (fn("return float((self.agent.position + np.zeros(3))[0])"), ["broadcast", "line 4"]),
        (fn("return self.agent.position"), ["shape (2,)", "one float"]),
    ],
    "attribute_hallucination": [
        (fn("return float(self.agent.positon[0])"), ["positon", "Closest valid names: position", "Agent has:"]),
        (fn("return self.target.position[0]"), ["Env has no attribute 'target'", "agent, distance_to_goal, dt, goal"]),
    ],
    "class_attribute_misuse": [
        (fn("return float(self.goal.velocity[0])"), ["not an attribute of Goal but of Agent", "self.agent.velocity"]),
    ],
    "wrong_package": [
        (fn("return 0.0", "import pandas as pd"), ["'pandas' is not available", "allowed imports"]),
        (fn("return float(np.linalg.normm(action))"), ["no attribute 'normm'", "norm"]),
    ],
    "forbidden": [
        (fn("import os\nos.remove('x')\nreturn 0.0", ""), ["import of 'os' is not allowed"]),
        (fn("return ().__class__"), ["dunder attribute '__class__'"]),
    ],
    "timeout": [(fn("while True:\n    pass"), ["time limit"])],
    "non_finite": [(fn("return float(np.log(0.0))"), ["non-finite", "np.clip"]), (fn("return float('nan')"), ["nan"])],
    "bad_signature": [
        (
            "def reward(self, action):\n    return 0.0\n",
            ["does not define `def compute_dense_reward(self, action) -> float`"],
        ),
        ("def compute_dense_reward(self, obs, action):\n    return 0.0\n", ["wrong parameters"]),
    ],
    "runtime_error": [(fn("return 1.0 / (self.dt - self.dt)"), ["ZeroDivisionError", "line 4"])],
}


@pytest.mark.parametrize(
    "error_type,code,needles", [(et, c, n) for et, cases in CASES.items() for c, n in cases], ids=lambda v: str(v)[:30]
)
def test_error_class(cfg, error_type, code, needles):
    report = validate(code, "toy/reach", config=cfg)
    assert not report.valid
    assert report.error_type == error_type, (report.error_type, report.message)
    for needle in needles:
        assert needle in report.message, (needle, report.message)


def test_no_code():
    with pytest.raises(RewardCodeError) as ei:
        extract_code("I think the reward should be the negative distance.")
    assert ei.value.error_type == "no_code"
    assert "```python" in ei.value.reason


def test_every_class_is_covered():
    assert set(CASES) | {"no_code"} == set(ERROR_TYPES)
