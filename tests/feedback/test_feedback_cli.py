"""`t2r feedback` and `t2r run --interactive`, driven as a user would (real CLI in a subprocess)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from feedback_helpers import REWARD_1, REWARD_2, TASK, tree_hashes, write_config, write_session


def t2r(args, cwd, plugin_path, input=None, timeout=300):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugin_path), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "t2r_core", *args], cwd=cwd, env=env, input=input,
                          capture_output=True, text=True, timeout=timeout)


def test_human_feedback_starts_iteration_2_with_the_papers_prompt(tmp_path, example_plugin_path, pendulum):
    s1 = write_session(tmp_path / "session-1.json", [REWARD_1])
    s2 = write_session(tmp_path / "session-2.json", [REWARD_2])
    write_config(tmp_path, s1)
    p = t2r(["run", TASK, "--json"], tmp_path, example_plugin_path)
    assert p.returncode == 0, p.stderr
    first = json.loads(p.stdout)
    run_dir = tmp_path / "runs" / first["id"]
    iter1 = tree_hashes(run_dir / "iter-1")

    p = t2r(["feedback", first["id"], "--text", "Keep it upright once it is up; it falls back down.",
             "--description", "It swings up but falls over right after.", "--set", f"llm.replay={s2}"],
            tmp_path, example_plugin_path)
    assert p.returncode == 0, p.stderr
    assert "iteration 2: success rate:" in p.stdout and "success curve:" in p.stdout
    assert f"report: runs/{first['id']}/report.html" in p.stdout

    data = json.loads((run_dir / "run.json").read_text())
    assert [i["n"] for i in data["iterations"]] == [1, 2]
    it2 = data["iterations"][1]
    assert it2["feedback"] == "Keep it upright once it is up; it falls back down."
    assert it2["description"] == "It swings up but falls over right after."
    assert it2["previous"] == 1 and all(it2["stages"][s]["state"] == "done" for s in it2["stages"])
    assert tree_hashes(run_dir / "iter-1") == iter1  # iteration 1 is kept as it was

    prompt = (run_dir / "iter-2" / "prompt.md").read_text()
    # the paper's feedback prompt: previous code, what was seen, the feedback, re-imagine the steps
    assert "balance_bonus = 1.0 if upright > 1.0 else 0.0" in prompt
    assert "What we saw: It swings up but falls over right after." in prompt
    assert "(Measured: After 256 environment steps the policy trained on this reward succeeded in" in prompt
    assert "feedback: Keep it upright once it is up; it falls back down." in prompt
    assert "re-imagine which steps of the task are missed or wrong" in prompt
    assert (run_dir / "iter-2" / "reward.py").read_text() == REWARD_2
    assert (run_dir / "iter-2" / "seed-0" / "policy.zip").is_file()

    html = (run_dir / "report.html").read_text()
    assert "Reward diff: iteration 1 → 2" in html
    assert "What was seen:</b> It swings up but falls over right after." in html
    assert "hold_bonus = 1.0 if upright &gt; 0.95 else 0.0" in html

    # what automatic feedback would tell the LLM about iteration 1
    p = t2r(["terms", first["id"], "--iteration", "1"], tmp_path, example_plugin_path)
    assert p.returncode == 0, p.stderr
    assert "- balance_bonus: [0, 0, 0], Max: 0, Mean: 0, Min: 0 (constant: it never changed)" in p.stdout

    # no text and no --auto is a usage error, not a silent iteration
    p = t2r(["feedback", first["id"]], tmp_path, example_plugin_path)
    assert p.returncode == 2 and "--text" in p.stderr


def test_interactive_run_asks_after_each_iteration_until_an_empty_answer(tmp_path, example_plugin_path, pendulum):
    s = write_session(tmp_path / "session.json", [REWARD_1, REWARD_2])
    write_config(tmp_path, s)
    answers = "It spins around the pivot and never stops at the top.\nStop spinning and hold it upright.\n\n\n"
    p = t2r(["run", TASK, "--interactive"], tmp_path, example_plugin_path, input=answers)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    # after each iteration: success rate, a text curve, the report's path; then the two questions
    assert out.count("What did you see?") == 2 and out.count("Feedback for the next reward") == 2
    assert "iteration 1: success rate:" in out and "iteration 2: success rate:" in out
    assert out.count("success curve: 0..256 steps ") == 2
    assert "report: " in out and "plot: " in out
    run_dir = next((tmp_path / "runs").iterdir())
    data = json.loads((run_dir / "run.json").read_text())
    assert [i["n"] for i in data["iterations"]] == [1, 2]  # the empty answer ended the loop
    prompt = (run_dir / "iter-2" / "prompt.md").read_text()
    assert "What we saw: It spins around the pivot and never stops at the top." in prompt
    assert "Stop spinning and hold it upright." in prompt
    assert data["iterations"][1]["feedback"] == "Stop spinning and hold it upright."
