"""kill -9 in the middle of training, then `t2r run --resume`: it continues and loses nothing finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from training_helpers import TASK

from t2r_core.evaluation import read_curve

pytestmark = pytest.mark.slow

TOTAL = 12288
EVERY = 2048


def _latest_ckpt(runs: Path) -> tuple[Path | None, int]:
    for p in runs.glob("*/iter-1/seed-0/checkpoints/latest.json"):
        try:
            return p.parents[3], int(json.loads(p.read_text())["steps"])
        except (ValueError, KeyError):  # pragma: no cover - atomic writes make this unreachable
            pass
    return None, 0


def test_sigkill_mid_training_then_resume(tmp_path, mujoco_available):
    runs = tmp_path / "runs"
    env = dict(os.environ, T2R_RUNS_DIR=str(runs), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "t2r_core", "train", TASK, "--reward", "expert", "--steps", str(TOTAL),
           "--eval-every", str(EVERY), "--episodes", "2", "--hp", "n_envs=4", "--no-video", "--no-progress"]
    log = (tmp_path / "first.log").open("w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 600
        run_dir, steps = None, 0
        while time.monotonic() < deadline and proc.poll() is None:
            run_dir, steps = _latest_ckpt(runs)
            if steps >= 2 * EVERY:
                break
            time.sleep(0.2)
        assert proc.poll() is None, (tmp_path / "first.log").read_text()
        assert run_dir is not None and steps >= 2 * EVERY
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    assert proc.returncode == -signal.SIGKILL

    # What the killed process left: a run "running", a checkpoint, curve points.
    data = json.loads((run_dir / "run.json").read_text())
    assert data["state"] == "running"
    assert data["iterations"][0]["seeds"]["0"]["state"] == "running"
    seed_dir = run_dir / "iter-1" / "seed-0"
    ckpt_steps = int(json.loads((seed_dir / "checkpoints" / "latest.json").read_text())["steps"])
    before = [p for p in read_curve(seed_dir / "curves.csv") if p.steps <= ckpt_steps]
    assert [p.steps for p in before][:3] == [0, EVERY, 2 * EVERY]

    p = subprocess.run([sys.executable, "-m", "t2r_core", "run", "--resume", run_dir.name, "--no-progress"],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"resuming {run_dir.name}" in p.stdout
    assert "success rate:" in p.stdout and "report:" in p.stdout

    data = json.loads((run_dir / "run.json").read_text())
    assert data["state"] == "done"
    seed = data["iterations"][0]["seeds"]["0"]
    assert seed["state"] == "done" and seed["resumed_from"] == ckpt_steps and seed["steps"] >= TOTAL
    after = read_curve(seed_dir / "curves.csv")
    steps = [q.steps for q in after]
    assert steps == sorted(set(steps)), "no step evaluated twice"
    assert after[: len(before)] == before, "every point recorded before the kill is kept as it was"
    assert steps[-1] >= TOTAL and len(after) > len(before)
    assert all(s % EVERY == 0 for s in steps)
    assert (seed_dir / "policy.zip").is_file() and (run_dir / "report.html").is_file()
    # a finished run resumes to "already finished", changing nothing
    p2 = subprocess.run([sys.executable, "-m", "t2r_core", "run", "--resume", run_dir.name],
                        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert p2.returncode == 0 and "already finished" in p2.stdout
    assert read_curve(seed_dir / "curves.csv") == after
