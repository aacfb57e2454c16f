"""The store across processes: written in one, read in another; never downloads a model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("t2r_chroma")

HERE = Path(__file__).parent

# Runs in a child process: records every network attempt with an audit hook,
# then does what argv[1] says against the store at argv[2].
CHILD = textwrap.dedent(
    """
    import json, sys
    attempts = []

    def audit(event, args):
        if event in ("socket.connect", "socket.getaddrinfo", "urllib.Request"):
            attempts.append(f"{event} {args[:2]!r}")

    sys.addaudithook(audit)
    sys.path.insert(0, sys.argv[3])
    from retrieval_examples import make_examples
    from t2r_core.protocols import RewardExample
    from t2r_chroma.store import ChromaRetriever

    mode, path = sys.argv[1], sys.argv[2]
    out = {}
    if mode == "write":
        r = ChromaRetriever(path, seed_examples=make_examples())
        r.add([RewardExample("Make the ant spin in place.", "def compute_dense_reward(self, action):\\n    return 1.0\\n",
                             "mujoco/ant-spin", "mujoco", provenance="run:child", success_rate=0.75)])
    else:
        r = ChromaRetriever(path, seed=False)  # nothing written here: all of it comes from disk
    out["list"] = [e.to_dict() for e in r.list()]
    out["query"] = [[h.example.key, round(h.score, 5)] for h in r.query("spin around", 3, family="mujoco")]
    out["excluded"] = [h.example.task_id for h in r.query("Make the ant spin in place.", 20, family="mujoco",
                                                          exclude_task="mujoco/ant-spin")]
    coll = r._collection()
    out["ef"] = coll.configuration_json.get("embedding_function", {}).get("name")
    out["network"] = attempts
    print("RESULT " + json.dumps(out))
    """
)


def _child(mode: str, store: Path, home: Path) -> dict:
    env = dict(os.environ)
    env.update(
        HOME=str(home),
        XDG_CACHE_HOME=str(home / ".cache"),
        HF_HOME=str(home / ".cache" / "huggingface"),
        HF_HUB_OFFLINE="1",
        ANONYMIZED_TELEMETRY="False",
    )
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(store), str(HERE)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def test_persistence_across_processes_and_no_download(tmp_path):
    store, home = tmp_path / "pool", tmp_path / "home"
    home.mkdir()
    written = _child("write", store, home)
    read = _child("read", store, home)
    assert read["list"] == written["list"]
    assert read["query"] == written["query"]
    assert read["query"][0][0] == "run:child:mujoco/ant-spin"
    assert "mujoco/ant-spin" not in read["excluded"] and read["excluded"]
    assert any(e["provenance"] == "run:child" and e["success_rate"] == 0.75 for e in read["list"])
    # our embedding function is what the collection persisted, never chroma's default ...
    assert written["ef"] == read["ef"] == "t2r_sentence_transformer"
    # ... and nothing was fetched: no network attempt, no chroma ONNX model, no HF download
    assert written["network"] == [] and read["network"] == []
    assert not (home / ".cache" / "chroma").exists()
    hub = home / ".cache" / "huggingface" / "hub"
    assert not hub.exists() or not any(hub.iterdir())
