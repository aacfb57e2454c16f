"""``t2r prompt``, ``t2r generate``, ``t2r validate`` (in-process with the toy family, and the real console script)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from gen_toyenv import EXPERT

from tests.conftest import run_t2r


@pytest.fixture
def cli(toy_registry, tmp_path, monkeypatch):
    from t2r_core.cli import _build

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("T2R_RETRIEVER__NAME", "lexical")
    monkeypatch.setenv("T2R_RETRIEVER__PATH", str(tmp_path / "pool"))
    group = _build()

    def invoke(*args: str):
        return CliRunner().invoke(group, list(args), catch_exceptions=False)

    return invoke


def test_prompt_prints_the_exact_prompt(cli, cfg):
    from t2r_core.generation import build_prompt, render_prompt

    r = cli("prompt", "toy/reach")
    assert r.exit_code == 0
    assert r.output == render_prompt(build_prompt("toy/reach", config=cfg))
    r = cli("prompt", "toy/reach", "--instruction", "Circle the goal.", "--few-shot", "0", "--json")
    messages = json.loads(r.output)
    assert messages[1]["content"].count("Circle the goal.") == 1
    assert "Here are some examples" not in messages[1]["content"]


def test_prompt_unknown_task(cli):
    r = cli("prompt", "toy/reech")
    assert r.exit_code == 2 and "toy/reach" in r.output


def test_generate_with_the_library(cli, tmp_path):
    r = cli("generate", "toy/reach", "--out", str(tmp_path / "out"))
    assert r.exit_code == 0, r.output
    assert "reused a library reward of toy/reach" in r.output
    assert "def compute_dense_reward" in r.output
    assert (tmp_path / "out" / "reward.py").read_text().strip() == EXPERT.strip()
    r = cli("generate", "toy/reach", "--llm", "library", "--json")
    d = json.loads(r.output)
    assert d["valid"] and d["backend"] == "library" and "reused a library reward" in d["note"]


def test_generate_with_a_failing_replay_exits_1(cli, tmp_path):
    p = tmp_path / "s.jsonl"
    p.write_text(json.dumps({"reply": "no code here"}) + "\n")
    r = cli("generate", "toy/reach", "--llm", "replay", "--json", "--few-shot", "0")
    assert r.exit_code != 0  # no session file configured: a clear error


def test_validate_exit_codes_and_json(cli, tmp_path):
    good = tmp_path / "good.py"
    good.write_text(EXPERT)
    bad = tmp_path / "bad.py"
    bad.write_text(EXPERT.replace("self.agent.position", "self.agent.pos"))
    r = cli("validate", "toy/reach", str(good))
    assert r.exit_code == 0 and "valid" in r.output
    r = cli("validate", "toy/reach", str(bad), "--json")
    assert r.exit_code == 1
    d = json.loads(r.output)
    assert set(d) == {"valid", "error_type", "message", "details"}
    assert d["valid"] is False and d["error_type"] == "attribute_hallucination"
    reply = tmp_path / "reply.md"
    reply.write_text(f"Here it is:\n```python\n{EXPERT}```\n")
    assert cli("validate", "toy/reach", str(reply)).exit_code == 0
    prose = tmp_path / "prose.md"
    prose.write_text("no code at all")
    r = cli("validate", "toy/reach", str(prose), "--json")
    assert r.exit_code == 1 and json.loads(r.output)["error_type"] == "no_code"


def test_real_console_script_on_an_installed_plugin(tmp_path, with_example_plugin, example_plugin_path):
    from t2r_pendulum.plugin import EXPERT_REWARD

    f = tmp_path / "r.py"
    f.write_text(EXPERT_REWARD)
    env = {"T2R_RETRIEVER__NAME": "lexical", "T2R_RETRIEVER__PATH": str(tmp_path / "pool")}
    r = run_t2r("validate", "pendulum/swing-up", str(f), "--json", env=env, cwd=tmp_path,
                pythonpath=[example_plugin_path])
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["valid"] is True
    f.write_text("import os\n" + EXPERT_REWARD)
    r = run_t2r("validate", "pendulum/swing-up", str(f), "--json", env=env, cwd=tmp_path,
                pythonpath=[example_plugin_path])
    assert r.returncode == 1 and json.loads(r.stdout)["error_type"] == "forbidden"


def test_real_console_script_generates_for_mujoco(tmp_path):
    from t2r_core.plugins import get_registry

    if "mujoco/hopper-move-forward" not in get_registry().tasks:
        pytest.skip("t2r-mujoco is not installed")
    env = {"T2R_RETRIEVER__NAME": "lexical", "T2R_RETRIEVER__PATH": str(tmp_path / "pool")}
    r = run_t2r("generate", "mujoco/hopper-move-forward", "--json", "--out", str(tmp_path / "o"), env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["valid"] and "mujoco/hopper-move-forward" in d["note"]
    assert (tmp_path / "o" / "transcript.jsonl").exists()
