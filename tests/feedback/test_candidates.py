"""Several candidates per iteration: each trained with the full budget, the best kept, all recorded."""

from __future__ import annotations

import json

from feedback_helpers import BREAKS_IN_TRAINING, REWARD_1, REWARD_2, TASK, api, write_session

from t2r_core.feedback import choose_best


def test_two_candidates_the_better_one_is_kept_and_all_are_recorded(tmp_path, pendulum):
    # iteration 1: a reward that breaks during training, then a good one; iteration 2 (automatic feedback): two
    # valid rewards, both trained
    session = write_session(tmp_path / "session.json", [BREAKS_IN_TRAINING, REWARD_1, REWARD_1, REWARD_2])
    t2r = api(tmp_path, session)
    res = t2r.refine(TASK, iterations=1, auto=True, candidates=2)
    assert res.iteration == 2 and res.state == "done"
    run_dir = res.path
    data = json.loads((run_dir / "run.json").read_text())
    it1, it2 = data["iterations"]

    # every candidate has its own directory with its reward, validation and (when trained) seeds
    for it in (it1, it2):
        d = run_dir / it["dir"]
        for j in (1, 2):
            c = d / f"cand-{j}"
            assert (c / "reward.py").is_file() and (c / "validation.json").is_file() and (c / "prompt.md").is_file()
    assert it1["candidates"] == 2 and [r["j"] for r in it1["candidate_results"]] == [1, 2]
    bad, good = it1["candidate_results"]
    assert bad["valid"] is True and bad["state"] == "failed"  # valid code that fails in training loses
    assert bad["error"]["error_type"] == "runtime_error" and "ZeroDivisionError" in bad["error"]["message"]
    assert good["state"] == "done" and it1["chosen"] == 2
    assert (run_dir / "iter-1" / "reward.py").read_text() == REWARD_1  # the winner is the iteration's reward
    assert (run_dir / "iter-1" / "seed-0" / "policy.zip").is_file()
    assert (run_dir / "iter-1" / "cand-2" / "seed-0" / "curves.csv").is_file()
    assert it1["stages"]["evaluate"]["state"] == "done" and it1["stages"]["evaluate"]["chosen"] == 2
    assert it1["seeds"]["0"]["policy"] == "iter-1/seed-0/policy.zip"

    # iteration 2: both trained; the choice follows success, then env return
    recs = it2["candidate_results"]
    assert [r["state"] for r in recs] == ["done", "done"]
    assert all(r["success_rate"] is not None and r["env_return"] is not None for r in recs)
    assert it2["chosen"] == choose_best(recs)["j"]
    winner = (run_dir / "iter-2" / f"cand-{it2['chosen']}" / "reward.py").read_text()
    assert (run_dir / "iter-2" / "reward.py").read_text() == winner
    prompt = (run_dir / "iter-2" / "cand-1" / "prompt.md").read_text()
    assert "Max: " in prompt and "reward function you wrote last time" in prompt  # feedback reaches each candidate
    assert res.success_rate == it2["stages"]["evaluate"]["success_rate"]

    html = (run_dir / "report.html").read_text()
    assert html.count("<h3>Candidates (2)</h3>") == 2 and html.count("✔ kept") == 2
    assert "Reward diff: iteration 1 → 2" in html
    # a later `t2r eval`-style re-evaluation uses the winner's policy in iter-N/
    out = t2r.evaluate(res.id, episodes=1)
    assert 0.0 <= out.success_rate <= 1.0


def test_an_interrupted_candidate_iteration_resumes_and_keeps_finished_candidates(tmp_path, pendulum):
    from feedback_helpers import tree_hashes

    session = write_session(tmp_path / "session.json", [REWARD_1, REWARD_2])
    seen: list[str] = []

    def log(msg: str) -> None:  # Ctrl-C while candidate 2 trains, after its checkpoint at step 128
        seen.append(msg)
        if any("candidate 2: train" in m for m in seen) and msg.strip().startswith("step      256"):
            raise KeyboardInterrupt

    t2r = api(tmp_path, session, log=log)
    try:
        t2r.refine(TASK, iterations=0, candidates=2)
        raise AssertionError("the interruption did not happen")
    except KeyboardInterrupt:
        pass
    run_dir = next((tmp_path / "runs").iterdir())
    data = json.loads((run_dir / "run.json").read_text())
    assert data["state"] == "interrupted" and data["iterations"][0]["stages"]["generate"]["state"] != "done"
    assert [r["state"] for r in data["iterations"][0]["candidate_results"]] == ["done", "pending"]
    cand1 = tree_hashes(run_dir / "iter-1" / "cand-1")

    res = api(tmp_path, session).resume(run_dir.name)  # a fresh process would do the same (t2r run --resume)
    assert res.state == "done"
    data = json.loads((run_dir / "run.json").read_text())
    it = data["iterations"][0]
    assert [r["state"] for r in it["candidate_results"]] == ["done", "done"]
    assert tree_hashes(run_dir / "iter-1" / "cand-1") == cand1  # the finished candidate was not redone
    cand2 = json.loads((run_dir / "iter-1" / "cand-2" / "candidate.json").read_text())
    assert cand2["iterations"][0]["seeds"]["0"]["resumed_from"] == 128  # continued from its checkpoint
    assert it["chosen"] == choose_best(it["candidate_results"])["j"]
    assert all(it["stages"][s]["state"] == "done" for s in it["stages"])
