"""Prompts, backends, the repair loop and what generate() writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from gen_toyenv import EXPERT

from t2r_core.config import load_config
from t2r_core.errors import LLMError, UnknownNameError
from t2r_core.generation import (
    Feedback,
    build_prompt,
    generate,
    make_backend,
    make_retriever,
    render_prompt,
)
from t2r_core.protocols import RewardExample

HALLUCINATED = """I will use the distance to the goal.

```python
import numpy as np


def compute_dense_reward(self, action) -> float:
    # distance between the point and the goal
    return -float(np.linalg.norm(self.goal.position - self.agent.positon))
```
"""
FIXED = """Sorry, the attribute is `position`.

```python
import numpy as np


def compute_dense_reward(self, action) -> float:
    # distance between the point and the goal, and a small action penalty
    dist = float(np.linalg.norm(self.goal.position - self.agent.position))
    return -dist - 0.01 * float(np.sum(np.square(action)))
```
"""


def with_llm(cfg, **llm):
    return cfg.model_copy(update={"llm": cfg.llm.model_copy(update=llm)})


def session(tmp_path: Path, *entries: dict) -> str:
    p = tmp_path / "session.jsonl"
    p.write_text("".join(json.dumps(e) + "\n" for e in entries))
    return str(p)


# ----------------------------------------------------------------------------- prompts
def test_prompt_follows_the_paper_structure(cfg):
    messages = build_prompt("toy/reach", config=cfg, few_shot=0)
    assert [m["role"] for m in messages] == ["system", "user"]
    assert "expert in robotics, reinforcement learning and code generation" in messages[0]["content"]
    user = messages[1]["content"]
    order = [
        "We are going to use a point mass on a plane",  # robot
        "Box(-1, 1, (2,)): the force along x and y",  # action space
        "1. the distance between the point and the goal",  # reward parts (the adapter's prompt_extras)
        "`Env`",  # root class named
        "class Agent:",  # the abstraction
        "Additional knowledge:",
        "nested if-else",
        "transforms3d.quaternions",
        "cdist(pointcloud1, pointcloud2, metric='sqeuclidean')",
        "5. The goal does not move during an episode.",  # the adapter's knowledge
        "I want it to fulfill the following task: Move the point mass to the goal and stop there.",
        "think step by step",
        "`def compute_dense_reward(self, action) -> float`",
        "returns the `reward : float` only",
        "comments as your thoughts",
    ]
    pos = [user.find(s) for s in order]
    assert all(p >= 0 for p in pos), [s for s, p in zip(order, pos) if p < 0]
    assert pos == sorted(pos)
    assert "Here are some examples" not in user


def test_default_reward_parts_without_extras(cfg, with_example_plugin):
    user = build_prompt("pendulum/swing-up", config=cfg, few_shot=0)[1]["content"]
    assert "1. the distance between the robot (or its end-effector) and the target object" in user
    assert "3. regularization of the robot's action" in user
    assert "[optional] extra constraints" in user


def test_instruction_override(cfg):
    user = build_prompt("toy/reach", config=cfg, instruction="Circle the goal.", few_shot=0)[1]["content"]
    assert "fulfill the following task: Circle the goal." in user


def test_few_shot_from_the_retriever_excludes_the_task_itself(cfg):
    user = build_prompt("toy/reach", config=cfg, few_shot=1)[1]["content"]
    assert "Here are some examples" in user
    assert "Instruction: Reach the goal quickly.\nReward function:\n```python\n" in user
    assert "Instruction: Move the point mass" not in user  # the task's own expert entry is not an example
    # default k comes from the config (paper: 1)
    assert build_prompt("toy/reach", config=cfg)[1]["content"] == user


def test_explicit_few_shot_examples(cfg):
    ex = RewardExample("Do a thing.", "def compute_dense_reward(self, action):\n    return 1.0\n", "toy/x", "toy")
    user = build_prompt("toy/reach", config=cfg, few_shot=[ex])[1]["content"]
    assert "Instruction: Do a thing.\nReward function:\n```python\ndef compute_dense_reward(self, action):" in user


def test_feedback_prompt(cfg):
    fb = Feedback(previous_code=EXPERT, description="The point overshoots the goal.", text="Stop at the goal.")
    user = build_prompt("toy/reach", config=cfg, few_shot=0, feedback=fb)[1]["content"]
    assert "Here is the reward function you wrote last time:\n```python\nimport numpy as np" in user
    assert "The point overshoots the goal." in user and "Stop at the goal." in user
    assert "re-imagine which steps of the task are missed or wrong" in user
    assert user.index("fulfill the following task") < user.index("you wrote last time")


def test_render_prompt_shows_every_message(cfg):
    text = render_prompt(build_prompt("toy/reach", config=cfg, few_shot=0))
    assert text.startswith("## system\n") and "\n## user\n" in text


def test_templates_are_package_files():
    from importlib import resources

    names = {p.name for p in (resources.files("t2r_core") / "templates").iterdir()}
    assert {"system.md", "prompt.md", "knowledge.md", "few_shot.md", "feedback.md", "error_fix.md"} <= names


# ----------------------------------------------------------------------------- backends
def test_make_backend_and_retriever(cfg):
    from t2r_core.plugins import get_registry

    assert make_backend(cfg).name == "library"
    with pytest.raises(UnknownNameError):
        make_backend(with_llm(cfg, model="no-such-model-xyz"))
    auto = cfg.model_copy(update={"retriever": cfg.retriever.model_copy(update={"name": "auto"})})
    expected = "chroma" if "chroma" in get_registry().retrievers else "lexical"
    assert make_retriever(auto).name == expected


def test_library_backend_says_it_reused_a_reward(cfg, tmp_path):
    res = generate("toy/reach", config=cfg, out_dir=tmp_path / "out")
    assert res.valid and res.backend == "library"
    assert res.candidate.origin == "library"
    assert res.candidate.code.strip() == EXPERT.strip()  # its own expert entry is allowed here
    assert "reused a library reward of toy/reach" in res.note and "provenance expert" in res.note
    assert "No language model was asked" in res.rounds[0].reply
    assert "reused a library reward" in (tmp_path / "out" / "reply.md").read_text()


def test_library_backend_for_another_instruction(cfg):
    res = generate("toy/reach", config=cfg, instruction="Reach the goal quickly.")
    assert res.valid and "toy/quick-reach" in res.note


def test_library_backend_with_an_empty_family(cfg, monkeypatch):
    from gen_toyenv import ToyFamily

    monkeypatch.setattr(ToyFamily, "examples", lambda self: [])
    lexical = make_retriever(cfg)
    lexical._entries = {k: v for k, v in lexical._entries.items() if v.family != "toy"}
    with pytest.raises(LLMError) as ei:
        generate("toy/reach", config=cfg, retriever=lexical)
    assert "--llm" in ei.value.message


# ----------------------------------------------------------------------------- the repair loop
def test_replay_session_converges_after_a_repair(cfg, tmp_path):
    prompt = build_prompt("toy/reach", config=cfg)[1]["content"]
    path = session(tmp_path, {"prompt": prompt, "reply": HALLUCINATED}, {"reply": FIXED})
    res = generate("toy/reach", config=with_llm(cfg, model="replay", replay=path), out_dir=tmp_path / "out")
    assert res.valid, res.report.message
    assert [r.stage for r in res.rounds] == ["generate", "repair"]
    first, second = res.rounds
    assert first.report.error_type == "attribute_hallucination"
    assert "positon" in first.report.message and "position" in first.report.details["closest"]
    # the repair prompt carries the code, the classified error and what to do
    assert second.messages[-2] == {"role": "assistant", "content": HALLUCINATED}
    fix = second.messages[-1]["content"]
    assert "Error class: attribute_hallucination" in fix
    assert "Closest valid names: position" in fix
    assert "self.agent.positon" in fix and "```python" in fix
    assert res.candidate.round == 1 and res.candidate.origin == "replay"
    assert "0.01 * float(np.sum(np.square(action)))" in res.candidate.code
    out = tmp_path / "out"
    assert (out / "reward.py").read_text() == res.candidate.code
    assert json.loads((out / "validation.json").read_text())["valid"] is True
    rounds = [json.loads(line) for line in (out / "transcript.jsonl").read_text().splitlines()]
    assert [r["round"] for r in rounds] == [0, 1]
    assert {"messages", "reply", "model", "latency_s", "round"} <= set(rounds[0])
    reply_md = (out / "reply.md").read_text()
    assert "round 0" in reply_md and "round 1" in reply_md and "attribute_hallucination" in reply_md
    assert "I want it to fulfill" in (out / "prompt.md").read_text()


def test_transcript_replays_strictly(cfg, tmp_path):
    path = session(tmp_path, {"reply": HALLUCINATED}, {"reply": FIXED})
    generate("toy/reach", config=with_llm(cfg, model="replay", replay=path), out_dir=tmp_path / "a")
    again = generate("toy/reach", config=with_llm(cfg, model="replay", replay=str(tmp_path / "a" / "transcript.jsonl")))
    assert again.valid and len(again.rounds) == 2


def test_replay_prompt_mismatch_is_a_clear_error(cfg, tmp_path):
    path = session(tmp_path, {"prompt": "a different prompt", "reply": FIXED})
    with pytest.raises(LLMError) as ei:
        generate("toy/reach", config=with_llm(cfg, model="replay", replay=path))
    assert "does not match" in ei.value.message and "replay_lenient" in ei.value.message
    res = generate("toy/reach", config=with_llm(cfg, model="replay", replay=path, replay_lenient=True))
    assert res.valid


def test_replay_needs_a_file(cfg, tmp_path):
    with pytest.raises(LLMError):
        generate("toy/reach", config=with_llm(cfg, model="replay"))
    with pytest.raises(LLMError):
        generate("toy/reach", config=with_llm(cfg, model="replay", replay=str(tmp_path / "missing.jsonl")))


def test_replay_exhausted(cfg, tmp_path):
    path = session(tmp_path, {"reply": HALLUCINATED})
    with pytest.raises(LLMError) as ei:
        generate("toy/reach", config=with_llm(cfg, model="replay", replay=path))
    assert "exhausted" in ei.value.message


def test_repairs_are_bounded(cfg, tmp_path):
    path = session(tmp_path, {"reply": HALLUCINATED}, {"reply": "I give up."}, {"reply": HALLUCINATED})
    res = generate(
        "toy/reach", config=with_llm(cfg, model="replay", replay=path, max_repairs=2), out_dir=tmp_path / "o"
    )
    assert not res.valid and res.candidate is None
    assert [r.report.error_type for r in res.rounds] == [
        "attribute_hallucination",
        "no_code",
        "attribute_hallucination",
    ]
    assert res.report.error_type == "attribute_hallucination"
    assert (tmp_path / "o" / "validation.json").exists()


def test_no_repair_round_when_max_repairs_is_zero(cfg, tmp_path):
    path = session(tmp_path, {"reply": HALLUCINATED}, {"reply": FIXED})
    res = generate("toy/reach", config=with_llm(cfg, model="replay", replay=path, max_repairs=0))
    assert not res.valid and len(res.rounds) == 1


class Recorder:
    """A backend written in the test: records what it is asked and answers from a script."""

    name = "recorder"

    def __init__(self, script):
        self.script = list(script)
        self.calls = []

    def complete(self, messages, *, n=1, temperature=0.7, max_tokens=None, context=None):
        self.calls.append({"messages": messages, "n": n, "context": dict(context or {})})
        return self.script.pop(0)


def test_backend_receives_context_and_n(cfg):
    rec = Recorder([[HALLUCINATED], [FIXED]])
    res = generate("toy/reach", config=with_llm(cfg, n=1), backend=rec, few_shot=0)
    assert res.valid
    ctx = [c["context"] for c in rec.calls]
    assert ctx[0] == {
        "task_id": "toy/reach",
        "family": "toy",
        "instruction": "Move the point mass to the goal and stop there.",
        "stage": "generate",
        "round": 0,
    }
    assert ctx[1]["stage"] == "repair" and ctx[1]["round"] == 1
    assert res.candidate.origin == "llm"


def test_several_completions_take_the_first_valid(cfg):
    rec = Recorder([[HALLUCINATED, FIXED]])
    res = generate("toy/reach", config=with_llm(cfg, n=2), backend=rec, few_shot=0)
    assert res.valid and len(rec.calls) == 1 and rec.calls[0]["n"] == 2
    assert [(r.round, r.index, r.report.valid) for r in res.rounds] == [(0, 0, False), (0, 1, True)]


def test_generate_accepts_a_task_spec_and_logs(cfg):
    from t2r_core import get_task

    spec, _ = get_task("toy/reach")
    lines: list[str] = []
    res = generate(spec, config=cfg, log=lines.append)
    assert res.valid and any("round 0" in line for line in lines)


def test_config_default_backend_is_library(tmp_path):
    assert load_config(environ={}, cwd=tmp_path).llm.model == "library"
