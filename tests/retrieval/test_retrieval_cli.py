"""``t2r library list/search/add/rebuild`` on real stores (chroma, and the core's lexical)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from t2r_core.pool import expert_examples

REWARD = "import numpy as np\n\n\ndef compute_dense_reward(self, action) -> float:\n    return -float(np.sum(action ** 2))\n"


@pytest.fixture(scope="module")
def cli():
    from t2r_core.cli import _build

    return _build()


@pytest.fixture(params=["chroma", "lexical"])
def t2r(request, cli, tmp_path, monkeypatch):
    if request.param == "chroma":
        pytest.importorskip("t2r_chroma")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("T2R_RETRIEVER__PATH", str(tmp_path / "pool"))
    monkeypatch.setenv("T2R_RETRIEVER__NAME", request.param)
    monkeypatch.delenv("T2R_CONFIG", raising=False)
    runner = CliRunner()

    def invoke(*args: str, code: int = 0):
        res = runner.invoke(cli, list(args), catch_exceptions=False)
        assert res.exit_code == code, res.output
        return res

    invoke.kind = request.param
    return invoke


def _simple_run(root, rid="run-simple", task="mujoco/hopper-hop", instruction="Make the hopper hop in place.",
                success_rate=0.8, code=REWARD):
    d = root / "runs" / rid
    d.mkdir(parents=True)
    data = {"id": rid, "task": task, "instruction": instruction}
    if success_rate is not None:
        data["success_rate"] = success_rate
    (d / "run.json").write_text(json.dumps(data))
    (d / "reward.py").write_text(code)
    return d


def _store_run(root):
    """A run as the run store writes it: two iterations, success from the seeds' curves."""
    from t2r_core.runs import RunStore

    run = RunStore(root / "runs").create(task_id="mujoco/ant-spin", config={}, kind="run")
    for n, finals in ((1, (0.2, 0.4)), (2, (0.9, 0.7))):
        run.add_iteration(reward_source="llm", instruction="Make the ant spin in place.")
        (run.iter_dir(n) / "reward.py").write_text(REWARD.replace("-float", f"{n} - float"))
        for seed, final in enumerate(finals):
            sd = run.seed_dir(n, seed)
            sd.mkdir(parents=True)
            (sd / "curves.csv").write_text(
                "steps,success_rate,mean_reward_return,mean_env_return,episodes\n"
                f"1000,0.0,1,1,5\n2000,{final},2,2,5\n"
            )
    return run


def test_list_shows_the_seed(t2r):
    out = json.loads(t2r("library", "list", "--json").output)
    assert sorted(e["id"] for e in out) == sorted(e.key for e in expert_examples())
    for fam in {e.family for e in expert_examples()}:
        got = json.loads(t2r("library", "list", "--family", fam, "--json").output)
        assert got and all(e["family"] == fam for e in got)
    assert "entries" in t2r("library", "list").output


def test_add_a_simple_run_then_search(t2r, tmp_path):
    _simple_run(tmp_path)
    res = t2r("library", "add", "run-simple")
    assert "run:run-simple:mujoco/hopper-hop" in res.output
    entries = json.loads(t2r("library", "list", "--family", "mujoco", "--json").output)
    (e,) = [e for e in entries if e["provenance"] == "run:run-simple"]
    assert e["success_rate"] == pytest.approx(0.8) and e["code"] == REWARD and e["family"] == "mujoco"
    hits = json.loads(t2r("library", "search", "hop in place", "--family", "mujoco", "-k", "3", "--json").output)
    assert hits[0]["task_id"] == "mujoco/hopper-hop"
    hits = json.loads(
        t2r("library", "search", "hop in place", "--family", "mujoco", "--exclude-task", "mujoco/hopper-hop",
            "--json").output
    )
    assert all(h["task_id"] != "mujoco/hopper-hop" for h in hits)
    assert "mujoco/hopper-hop" in t2r("library", "search", "hop in place", "--code").output
    # adding again replaces the entry
    t2r("library", "add", str(tmp_path / "runs" / "run-simple"))
    entries = json.loads(t2r("library", "list", "--json").output)
    assert sum(e["provenance"] == "run:run-simple" for e in entries) == 1


def test_add_a_run_store_run_picks_the_best_iteration(t2r, tmp_path):
    run = _store_run(tmp_path)
    out = json.loads(t2r("library", "add", run.id, "--json").output)["added"]
    assert out["provenance"] == f"run:{run.id}" and out["task_id"] == "mujoco/ant-spin"
    assert out["success_rate"] == pytest.approx(0.8)  # iteration 2: mean of 0.9 and 0.7
    assert "2 - float" in out["code"]
    out = json.loads(t2r("library", "add", run.id, "--iteration", "1", "--json", "--min-success", "0.2").output)
    assert out["added"]["success_rate"] == pytest.approx(0.3) and "1 - float" in out["added"]["code"]
    t2r("library", "add", "latest")


def test_add_refuses_unverified_or_bad_rewards(t2r, tmp_path):
    _simple_run(tmp_path, "no-rate", success_rate=None)
    assert "no measured success rate" in t2r("library", "add", "no-rate", code=1).output
    t2r("library", "add", "no-rate", "--force")
    _simple_run(tmp_path, "low", success_rate=0.05)
    assert "--min-success" in t2r("library", "add", "low", code=1).output
    t2r("library", "add", "low", "--min-success", "0")
    _simple_run(tmp_path, "bad", code="def reward(self, action):\n    return 0.0\n")
    assert "compute_dense_reward" in t2r("library", "add", "bad", code=1).output
    assert "no run" in t2r("library", "add", "missing", code=1).output
    ids = {e["provenance"] for e in json.loads(t2r("library", "list", "--json").output)}
    assert {"run:no-rate", "run:low"} <= ids and "run:bad" not in ids


def test_rebuild_is_idempotent(t2r, tmp_path):
    _simple_run(tmp_path)
    t2r("library", "add", "run-simple")
    before = json.loads(t2r("library", "list", "--json").output)
    n1 = json.loads(t2r("library", "rebuild", "--json").output)["entries"]
    n2 = json.loads(t2r("library", "rebuild", "--json").output)["entries"]
    assert n1 == n2 == len(before)
    after = json.loads(t2r("library", "list", "--json").output)
    assert sorted(after, key=lambda e: e["id"]) == sorted(before, key=lambda e: e["id"])
    assert "rebuilt" in t2r("library", "rebuild").output


def test_auto_selects_chroma(cli, tmp_path, monkeypatch):
    pytest.importorskip("t2r_chroma")
    from t2r_core.cli.library import resolve_retriever
    from t2r_core.config import load_config

    monkeypatch.chdir(tmp_path)
    cfg = load_config(overrides={"retriever": {"name": "auto", "path": str(tmp_path / "p")}}, environ={})
    assert resolve_retriever(cfg).name == "chroma"
    cfg = load_config(overrides={"retriever": {"name": "lexical", "path": str(tmp_path / "p")}}, environ={})
    assert resolve_retriever(cfg).name == "lexical"


def test_add_reads_the_evaluate_stage(t2r, tmp_path):
    """The pipeline records the mean final success rate in the iteration's evaluate stage."""
    run = _store_run(tmp_path)
    run.set_stage(1, "evaluate", "done", success_rate=0.95, success_std=0.05)
    out = json.loads(t2r("library", "add", run.id, "--json").output)["added"]
    assert out["success_rate"] == pytest.approx(0.95) and "1 - float" in out["code"]


def test_add_refuses_an_oracle_run(t2r, tmp_path):
    from t2r_core.runs import RunStore

    run = RunStore(tmp_path / "runs").create(task_id="mujoco/hopper-move-forward", config={}, kind="train")
    run.add_iteration(reward_source="oracle", instruction="Control the Hopper to move in the forward direction.")
    assert "own reward" in t2r("library", "add", run.id, "--force", code=1).output


@pytest.mark.slow
def test_add_a_real_pipeline_run(tmp_path):
    """``t2r run`` (library reward, a few hundred steps), then ``t2r library add latest``: in separate processes."""
    import os
    import subprocess
    import sys

    from t2r_core.plugins import get_registry

    reg = get_registry()
    task = next((t for t in ("pendulum/swing-up", "mujoco/hopper-move-forward") if t in reg.tasks), None)
    if task is None or not reg.trainers:
        pytest.skip("needs an adapter with a short task and a trainer")
    env = dict(os.environ, T2R_RETRIEVER__PATH=str(tmp_path / "pool"), OMP_NUM_THREADS="1", MUJOCO_GL="egl")
    env.pop("T2R_CONFIG", None)
    t2r = [sys.executable, "-m", "t2r_core"]
    run = subprocess.run(
        [*t2r, "run", task, "--llm", "library", "--steps", "512", "--eval-every", "256", "--episodes", "1",
         "--no-video", "--no-progress"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    add = subprocess.run([*t2r, "library", "add", "latest", "--force", "--json"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert add.returncode == 0, add.stderr[-3000:]
    added = json.loads(add.stdout)["added"]
    (run_dir,) = [p for p in (tmp_path / "runs").iterdir() if (p / "run.json").is_file()]
    assert added["provenance"] == f"run:{run_dir.name}" and added["task_id"] == task
    assert added["code"] == (run_dir / "iter-1" / "reward.py").read_text()
    assert added["success_rate"] is not None
    listed = subprocess.run([*t2r, "library", "list", "--json"], cwd=tmp_path, env=env, capture_output=True,
                            text=True, timeout=300)
    assert any(e["id"] == added["id"] for e in json.loads(listed.stdout))
