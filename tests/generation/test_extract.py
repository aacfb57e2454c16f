"""Code extraction from LLM replies."""

from __future__ import annotations

import pytest

from t2r_core.errors import RewardCodeError
from t2r_core.extract import code_blocks, extract_code

FN = "def compute_dense_reward(self, action) -> float:\n    return 0.0\n"


def test_fenced_python_block_with_prose_around():
    reply = f"Let me think step by step.\n\n```python\nimport numpy as np\n\n{FN}```\n\nThis rewards nothing."
    code = extract_code(reply)
    assert code.startswith("import numpy as np")
    assert "def compute_dense_reward" in code and "step by step" not in code


@pytest.mark.parametrize("fence", ["```py", "```", "~~~python", "```Python3"])
def test_fence_variants(fence):
    close = "~~~" if fence.startswith("~") else "```"
    reply = f"Here:\n{fence}\n{FN}{close}\n"
    assert extract_code(reply) == FN


def test_non_python_blocks_are_ignored():
    reply = f"```bash\npip install numpy\n```\n```python\n{FN}```"
    assert code_blocks(reply) == [FN]
    assert extract_code(reply) == FN


def test_bare_code_without_fences():
    reply = "Sure. Here is the reward.\n\nimport numpy as np\n\n" + FN + "\nIt returns zero."
    code = extract_code(reply)
    assert code.startswith("import numpy as np") and "It returns zero" not in code
    compile(code, "<t>", "exec")


def test_whole_reply_is_code():
    assert extract_code(FN) == FN


def test_several_blocks_keeps_the_function_and_its_helpers():
    helpers = "import numpy as np\n\nSCALE = 2.0\n\ndef _dist(a, b):\n    return float(np.linalg.norm(a - b)) * SCALE\n"
    main = (
        "def compute_dense_reward(self, action) -> float:\n    return -_dist(self.agent.position, self.goal.position)\n"
    )
    unrelated = "def plot_something():\n    pass\n"
    reply = f"Helpers first:\n```python\n{helpers}```\nThen:\n```python\n{main}```\nAnd:\n```python\n{unrelated}```"
    code = extract_code(reply)
    assert "import numpy as np" in code and "def _dist" in code and "SCALE = 2.0" in code
    assert "plot_something" not in code
    ns: dict = {}
    exec(compile(code, "<t>", "exec"), ns)
    assert "compute_dense_reward" in ns


def test_several_versions_takes_the_last():
    v1 = FN.replace("0.0", "1.0")
    reply = f"First try:\n```python\n{v1}```\nCorrected:\n```python\n{FN}```"
    assert extract_code(reply) == FN


@pytest.mark.parametrize(
    "reply", ["", "   ", "I cannot help with that.", "The reward should be the distance to the goal."]
)
def test_prose_without_code_is_no_code(reply):
    with pytest.raises(RewardCodeError) as ei:
        extract_code(reply)
    assert ei.value.error_type == "no_code"
    assert "python" in ei.value.reason


def test_block_without_the_function_is_returned_for_the_checks():
    code = extract_code("```python\nx = 1\n```")
    assert code.strip() == "x = 1"


def test_unclosed_fence_of_a_truncated_reply():
    reply = "Step 1: think.\n\n```python\nimport numpy as np\n\n" + FN
    assert extract_code(reply) == "import numpy as np\n\n" + FN


def test_indented_fence_inside_a_list_item():
    body = "\n".join("   " + line for line in FN.splitlines())
    reply = f"1. Here:\n   ```python\n{body}\n   ```\n"
    assert extract_code(reply) == FN
