"""`llm.record`: the session file the core replay backend plays back."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from t2r_litellm.backend import LiteLLMBackend
from t2r_litellm.testing import FakeProvider, Step

from t2r_core.config import LLMConfig
from t2r_core.errors import LLMError
from t2r_core.generation_backends import ReplayBackend

CONV = [{"role": "system", "content": "sys"}, {"role": "user", "content": "write a reward"}]


def test_record_then_replay(provider: FakeProvider, tmp_path: Path) -> None:
    session = tmp_path / "sub" / "session.jsonl"
    cfg = LLMConfig(model="openai/test-model", api_base=provider.url + "/v1", record=str(session), max_retries=0)
    backend = LiteLLMBackend(cfg)
    provider.push(Step(replies=["a", "b"]), Step(status=401), Step(replies=["c"]))
    assert backend.complete(CONV, n=2, context={"task_id": "t/x", "stage": "generate"}) == ["a", "b"]
    with pytest.raises(LLMError):
        backend.complete(CONV)
    follow_up = CONV + [{"role": "assistant", "content": "a"}, {"role": "user", "content": "fix it"}]
    # a second backend of the same process (the next iteration of a run) appends to the same session
    LiteLLMBackend(cfg).complete(follow_up, context={"stage": "repair"})

    entries = [json.loads(x) for x in session.read_text().splitlines()]
    assert len(entries) == 2  # the failed call is not recorded
    assert entries[0]["messages"] == CONV and entries[0]["replies"] == ["a", "b"] and entries[0]["reply"] == "a"
    assert entries[0]["model"] == "openai/test-model" and entries[0]["n"] == 2
    assert entries[0]["context"] == {"task_id": "t/x", "stage": "generate"}
    assert entries[0]["usage"]["total_tokens"] > 0
    assert entries[1]["messages"] == follow_up

    replay = ReplayBackend(LLMConfig(model="replay", replay=str(session)))
    assert replay.complete(CONV, n=2) == ["a", "b"]
    assert replay.last_model == "openai/test-model"
    assert replay.complete(follow_up) == ["c"]
    with pytest.raises(LLMError, match="exhausted"):
        replay.complete(CONV)


def test_recording_starts_afresh_per_process(provider: FakeProvider, tmp_path: Path) -> None:
    session = tmp_path / "s.jsonl"
    session.write_text('{"reply": "stale entry from an older session"}\n')
    backend = LiteLLMBackend(LLMConfig(model="openai/test-model", api_base=provider.url + "/v1", record=str(session)))
    backend.complete(CONV)
    lines = session.read_text().splitlines()
    assert len(lines) == 1 and "stale" not in lines[0]


def test_replay_checks_the_conversation(provider: FakeProvider, tmp_path: Path) -> None:
    session = tmp_path / "s.jsonl"
    LiteLLMBackend(LLMConfig(model="openai/test-model", api_base=provider.url + "/v1", record=str(session))).complete(CONV)
    other = [{"role": "system", "content": "sys"}, {"role": "user", "content": "something else"}]
    with pytest.raises(LLMError, match="does not match"):
        ReplayBackend(LLMConfig(model="replay", replay=str(session))).complete(other)
    lenient = ReplayBackend(LLMConfig(model="replay", replay=str(session), replay_lenient=True))
    assert lenient.complete(other) == [provider.default_reply]
