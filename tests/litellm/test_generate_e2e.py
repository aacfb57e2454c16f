"""`t2r generate` end to end over real HTTP: the repair loop, transcripts with tokens, record then replay.

The LLM is a fake provider on 127.0.0.1 (a real server, the real litellm client):
its first reply uses an attribute the environment abstraction does not have,
its second reply (after the repair prompt) is a valid reward.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from t2r_litellm.testing import FakeProvider, Step

from t2r_core.plugins import Registry

T2R = [sys.executable, "-c", "from t2r_core.cli import main; main()"]

# per task: (reward with a hallucinated attribute, its name, the fixed reward)
REWARDS = {
    "mujoco/hopper-move-forward": (
        "def compute_dense_reward(self, action) -> float:\n"
        "    return float(self.robot.torso.forward_velocity)\n",
        "forward_velocity",
        "import numpy as np\n\n\n"
        "def compute_dense_reward(self, action) -> float:\n"
        "    forward = float(self.robot.torso.velocity[0])\n"
        "    healthy = 1.0 if self.robot.is_healthy else 0.0\n"
        "    return forward + healthy - 0.001 * float(np.sum(np.square(action)))\n",
    ),
    "pendulum/swing-up": (
        "def compute_dense_reward(self, action) -> float:\n"
        "    return float(self.pendulum.tip_height - 0.1 * self.pendulum.angular_velocity ** 2)\n",
        "tip_height",
        "import numpy as np\n\n\n"
        "def compute_dense_reward(self, action) -> float:\n"
        "    height = float(self.pendulum.tip_position[1])\n"
        "    return height - 0.1 * self.pendulum.angular_velocity ** 2 - 0.001 * float(np.sum(np.square(action)))\n",
    ),
}


def _task() -> str:
    known = Registry().tasks
    for task in REWARDS:  # mujoco first: it is part of `make install`; the pendulum is the docs example
        if task in known:
            return task
    pytest.skip("no env family with a known task is installed (adapters/mujoco or docs/examples/t2r-pendulum)")


def _reply(code: str, prose: str) -> str:
    return f"{prose}\n\n```python\n{code}```\n"


def _run(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    full_env = {**os.environ, **env}
    full_env.pop("T2R_CONFIG", None)
    return subprocess.run(T2R + args, cwd=cwd, env=full_env, capture_output=True, text=True, timeout=300)


def test_generate_repairs_a_hallucinated_attribute_then_replays(provider: FakeProvider, tmp_path: Path) -> None:
    task = _task()
    bad, bad_name, good = REWARDS[task]
    provider.push(
        Step(replies=[_reply(bad, "Here is a dense reward.")]),
        Step(replies=[_reply(good, "Fixed: I use only attributes of the abstraction.")]),
    )
    out, session = tmp_path / "out", tmp_path / "session.jsonl"
    proc = _run(
        ["generate", task, "--llm", "openai/test-model", "--few-shot", "0", "--out", str(out), "--record", str(session)],
        tmp_path,
        T2R_LLM__API_BASE=provider.url + "/v1",
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "attribute_hallucination" in proc.stderr and bad_name in proc.stderr
    assert (out / "reward.py").read_text().strip() == good.strip()

    # two real HTTP requests; the second carries the error-fix prompt naming the missing attribute
    reqs = provider.chat_requests()
    assert len(reqs) == 2 and all(r.path == "/v1/chat/completions" for r in reqs)
    assert all(r.body["model"] == "test-model" and r.body["temperature"] == 0.7 for r in reqs)
    repair = reqs[1].body["messages"]
    assert repair[-2]["role"] == "assistant" and bad_name in repair[-2]["content"]
    assert repair[-1]["role"] == "user" and bad_name in repair[-1]["content"]

    # transcript.jsonl: one line per reply, with the tokens the provider reported
    lines = [json.loads(x) for x in (out / "transcript.jsonl").read_text().splitlines()]
    assert [x["error_type"] for x in lines] == ["attribute_hallucination", None]
    for line in lines:
        assert line["model"] == "openai/test-model"
        assert line["usage"]["prompt_tokens"] > 0 and line["usage"]["completion_tokens"] > 0
        assert "cost_usd" in line["usage"]

    # the recorded session: one entry per call, in the replay backend's format
    entries = [json.loads(x) for x in session.read_text().splitlines()]
    assert len(entries) == 2
    assert entries[1]["messages"] == repair
    assert entries[1]["replies"] == [entries[1]["reply"]] and good.strip() in entries[1]["reply"]
    assert entries[1]["model"] == "openai/test-model" and entries[1]["usage"]["total_tokens"] > 0
    assert entries[0]["context"]["stage"] == "generate" and entries[1]["context"]["stage"] == "repair"

    # ... which the core `replay` backend plays back without any server
    provider.stop()
    out2 = tmp_path / "out2"
    proc = _run(
        ["generate", task, "--llm", "replay", "--few-shot", "0", "--out", str(out2)], tmp_path, T2R_LLM__REPLAY=str(session)
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out2 / "reward.py").read_text() == (out / "reward.py").read_text()
    assert "attribute_hallucination" in proc.stderr


def test_generate_with_env_var_alias_and_ollama(provider: FakeProvider, tmp_path: Path) -> None:
    """Swapping the LLM with one env var: an alias that routes to Ollama's /api/chat."""
    task = _task()
    _, _, good = REWARDS[task]
    provider.push(Step(replies=[_reply(good, "A reward.")]))
    proc = _run(
        ["generate", task, "--few-shot", "0", "--json"],
        tmp_path,
        T2R_LLM__MODEL="codellama-34b-instruct",
        T2R_LLM__API_BASE=provider.url,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert result["valid"] and result["backend"] == "litellm"
    assert result["rounds"][0]["model"] == "ollama_chat/codellama:34b-instruct"
    (req,) = provider.chat_requests()
    assert req.path == "/api/chat" and req.body["model"] == "codellama:34b-instruct"


def test_generate_reports_an_unreachable_server(tmp_path: Path) -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    task = _task()
    proc = _run(
        ["generate", task, "--llm", "ollama/codellama", "--few-shot", "0"],
        tmp_path,
        T2R_LLM__API_BASE=f"http://127.0.0.1:{port}",
        T2R_LLM__MAX_RETRIES="1",
    )
    assert proc.returncode != 0
    assert f"http://127.0.0.1:{port}" in proc.stderr and "ollama/codellama" in proc.stderr
    assert "T2R_LLM__API_BASE" in proc.stderr
    assert "Traceback" not in proc.stderr
