"""Run store, curves, aggregation, plot and report rendering (no training)."""

from __future__ import annotations

import json

import pytest

from t2r_core.errors import RunError
from t2r_core.evaluation import CurveLog, aggregate, plot_success, read_curve, truncate_curve
from t2r_core.protocols import EvalPoint
from t2r_core.report import code_diff_html, render_report
from t2r_core.runs import STAGES, RunStore, atomic_write_json


def test_atomic_json_leaves_no_temp_files(tmp_path):
    p = tmp_path / "a" / "run.json"
    atomic_write_json(p, {"x": 1})
    atomic_write_json(p, {"x": 2})
    assert json.loads(p.read_text()) == {"x": 2}
    assert [f.name for f in p.parent.iterdir()] == ["run.json"]
    assert oct(p.stat().st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode


def test_store_create_open_list_and_iterations(tmp_path):
    store = RunStore(tmp_path / "runs")
    run = store.create(task_id="mujoco/hopper-move-forward", config={"a": 1}, kind="run")
    assert run.id.endswith(run.id[-4:]) and "hopper-move-forward" in run.id
    it1 = run.add_iteration(reward_source="generate", instruction="hop")
    assert it1["n"] == 1 and set(it1["stages"]) == set(STAGES)
    run.set_stage(1, "generate", "done", origin="library")
    (run.iter_dir(1) / "reward.py").write_text("v1")
    it2 = run.add_iteration(reward_source="generate", instruction="hop", feedback="faster")
    assert it2["n"] == 2 and run.iter_dir(2).is_dir()
    assert (run.iter_dir(1) / "reward.py").read_text() == "v1"  # earlier iterations are never overwritten
    again = store.open(run.id)
    assert again.iteration(1)["stages"]["generate"]["state"] == "done"
    assert again.iteration()["feedback"] == "faster"
    assert store.open(str(run.path)).id == run.id
    assert store.open("latest").id == run.id
    assert [r.id for r in store.list()] == [run.id]
    with pytest.raises(RunError, match="did you mean"):
        store.open(run.id[:-1] + "x")


def test_stage_failure_is_recorded(tmp_path):
    run = RunStore(tmp_path).create(task_id="t/x", config={}, kind="train")
    run.add_iteration(reward_source="file", instruction="i")
    with pytest.raises(ValueError):
        with run.stage_running(1, "train"):
            raise ValueError("boom")
    st = RunStore(tmp_path).open(run.id).stage(1, "train")
    assert st["state"] == "failed" and st["error"]["message"] == "boom"


def test_curves_csv_roundtrip_truncate_and_torn_line(tmp_path):
    log = CurveLog(tmp_path / "curves.csv")
    for s in (0, 100, 200, 300):
        log.append(EvalPoint(s, s / 300, float(s), float(-s), 5))
    with (tmp_path / "curves.csv").open("a") as f:
        f.write("400,0.5,")  # what a kill -9 in the middle of a write leaves
    pts = read_curve(tmp_path / "curves.csv")
    assert [p.steps for p in pts] == [0, 100, 200, 300]
    assert pts[1].success_rate == pytest.approx(1 / 3, rel=1e-5)
    kept = truncate_curve(tmp_path / "curves.csv", 200)
    assert [p.steps for p in kept] == [0, 100, 200]
    assert [p.steps for p in read_curve(tmp_path / "curves.csv")] == [0, 100, 200]
    header = (tmp_path / "curves.csv").read_text().splitlines()[0]
    assert header.split(",")[:4] == ["steps", "success_rate", "mean_reward_return", "mean_env_return"]


def test_aggregate_mean_std_over_seeds():
    a = [EvalPoint(0, 0.0, 1.0, 1.0), EvalPoint(10, 1.0, 3.0, 2.0)]
    b = [EvalPoint(0, 0.0, 3.0, 1.0), EvalPoint(10, 0.5, 5.0, 2.0), EvalPoint(20, 1.0, 0.0, 0.0)]
    rows = aggregate([a, b])
    assert [r["steps"] for r in rows] == [0, 10, 20]
    assert rows[1]["success_rate"] == pytest.approx(0.75)
    assert rows[1]["success_rate_std"] == pytest.approx(0.25)
    assert rows[1]["mean_reward_return"] == pytest.approx(4.0)
    assert rows[2]["n"] == 1


def test_plot_is_a_png(tmp_path):
    curves = [[EvalPoint(s, min(1.0, s / 100), 0, 0) for s in range(0, 201, 50)] for _ in range(3)]
    out = plot_success({"generated": curves, "oracle": curves[:1]}, tmp_path / "p.png", title="t")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_report_shows_code_diff_between_iterations(tmp_path):
    run = RunStore(tmp_path).create(task_id="t/x", config={}, kind="run", instruction="hop",
                                    training={"trainer": "sb3-ppo", "seeds": [0], "total_steps": 10})
    run.add_iteration(reward_source="generate", instruction="hop")
    (run.iter_dir(1) / "reward.py").write_text("def compute_dense_reward(self, action):\n    return 1.0\n")
    it = run.add_iteration(reward_source="generate", instruction="hop", feedback="<b>jump</b> higher")
    it["previous"] = 1
    (run.iter_dir(2) / "reward.py").write_text("def compute_dense_reward(self, action):\n    return 2.0\n")
    html = render_report(run)
    assert "Reward diff: iteration 1 → 2" in html
    assert '<span class="del">-    return 1.0</span>' in html
    assert '<span class="add">+    return 2.0</span>' in html
    assert "&lt;b&gt;jump&lt;/b&gt;" in html  # user text is escaped
    assert "unchanged" in code_diff_html("a", "a", old_name="x", new_name="y")


def test_a_run_in_progress_cannot_be_resumed_twice(tmp_path):
    import fcntl

    from t2r_core.config import load_config
    from t2r_core.pipeline import Pipeline

    cfg = load_config(None, environ={}, cwd=str(tmp_path), overrides={"runs_dir": str(tmp_path)})
    run = RunStore(tmp_path).create(task_id="t/x", config=cfg.to_dict(), kind="train")
    run.add_iteration(reward_source="file", instruction="i")
    run.set_state("running")
    with (run.path / ".lock").open("a+") as held:  # what the live process holds
        fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(RunError, match="in progress in another process"):
            Pipeline(cfg).resume(run.id)
    assert RunStore(tmp_path).open(run.id).state == "running"  # untouched
