"""Few-shot wired end to end: the prompt of ``t2r prompt`` / ``t2r generate --few-shot 1`` holds the
nearest same-family pair of the pool, and never the task's own entry (the paper's rule)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from t2r_core.protocols import RewardExample

pytest.importorskip("t2r_core.generation")


@pytest.fixture(scope="module")
def cli():
    from t2r_core.cli import _build

    return _build()


@pytest.fixture(params=["chroma", "lexical"])
def env(request, tmp_path, monkeypatch):
    if request.param == "chroma":
        pytest.importorskip("t2r_chroma")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("T2R_RETRIEVER__PATH", str(tmp_path / "pool"))
    monkeypatch.setenv("T2R_RETRIEVER__NAME", request.param)
    monkeypatch.delenv("T2R_CONFIG", raising=False)
    return request.param


def _invoke(cli, *args: str) -> str:
    res = CliRunner().invoke(cli, list(args), catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res.output


def _retriever():
    from t2r_core.config import load_config
    from t2r_core.generation import make_retriever

    return make_retriever(load_config())


def _few_shot_section(prompt: str) -> str:
    head = "Here are some examples of task instructions and the reward functions written for them:"
    assert head in prompt
    return prompt.split(head, 1)[1].split("I want it to fulfill the following task:", 1)[0]


def _code(value: str) -> str:
    return f"def compute_dense_reward(self, action) -> float:\n    # {value}\n    return 0.0\n"


def test_prompt_has_the_nearest_same_family_pair_not_its_own(cli, env, tmp_path):
    from t2r_core.plugins import get_registry

    reg = get_registry()
    if not reg.tasks:
        pytest.skip("no adapter installed")
    task_id = "pendulum/swing-up" if "pendulum/swing-up" in reg.tasks else sorted(reg.tasks)[0]
    spec, _ = reg.task(task_id)
    fam = spec.family
    pool = _retriever()
    pool.add(
        [
            # the task's own entry from a run: must never be shown for it
            RewardExample(spec.instruction, _code("OWN_RUN_ENTRY"), task_id, fam, provenance="run:own", success_rate=1.0),
            # the same words in another family: the family filter keeps it out
            RewardExample(spec.instruction, _code("OTHER_FAMILY"), "otherfam/same-words", "otherfam", provenance="run:o"),
            # a close instruction in the same family: the expected example
            RewardExample(spec.instruction.rstrip(".") + " as quickly as possible.", _code("NEAREST_SAME_FAMILY"),
                          f"{fam}/close-variant", fam, provenance="run:near", success_rate=0.9),
        ]
    )
    (want,) = pool.query(spec.instruction, 1, family=fam, exclude_task=task_id)
    assert want.example.task_id == f"{fam}/close-variant"

    prompt = _invoke(cli, "prompt", task_id, "--few-shot", "1")
    shots = _few_shot_section(prompt)
    assert "NEAREST_SAME_FAMILY" in shots and want.example.instruction in shots
    assert "OWN_RUN_ENTRY" not in prompt and "OTHER_FAMILY" not in prompt
    own_expert = [e for e in pool.list(fam) if e.task_id == task_id and e.provenance == "expert"]
    for e in own_expert:
        assert e.code.strip() not in prompt

    out = tmp_path / "gen"
    _invoke(cli, "generate", task_id, "--few-shot", "1", "--out", str(out))
    written = (out / "prompt.md").read_text()
    assert "NEAREST_SAME_FAMILY" in _few_shot_section(written)
    assert "OWN_RUN_ENTRY" not in written and "OTHER_FAMILY" not in written

    # k = 0 turns few-shot off
    assert "Here are some examples" not in _invoke(cli, "prompt", task_id, "--few-shot", "0")


def test_paper_task_gets_its_sibling_expert(cli, env, tmp_path):
    """``mujoco/hopper-back-flip`` is shown the front-flip expert reward, not its own."""
    from t2r_core.plugins import get_registry
    from t2r_core.pool import expert_examples

    task_id = "mujoco/hopper-back-flip"
    if task_id not in get_registry().tasks:
        pytest.skip("mujoco adapter not installed")
    experts = {e.task_id: e for e in expert_examples("mujoco")}
    out = tmp_path / "gen"
    _invoke(cli, "generate", task_id, "--few-shot", "1", "--out", str(out))
    prompt = (out / "prompt.md").read_text()
    shots = _few_shot_section(prompt)
    assert experts["mujoco/hopper-front-flip"].code.strip() in shots
    assert experts["mujoco/hopper-front-flip"].instruction in shots
    assert experts[task_id].code.strip() not in prompt
