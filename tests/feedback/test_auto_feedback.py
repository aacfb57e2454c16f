"""Automatic reflection: per-term statistics recorded during training reach the next prompt."""

from __future__ import annotations

import json

import numpy as np
import pytest
from feedback_helpers import REWARD_1, REWARD_2, TASK, api, write_session

from t2r_core.errors import RewardCodeError
from t2r_core.rewardfn import compile_reward


class _View:
    class pendulum:  # noqa: N801 - mimics the abstraction's attribute
        angle = 0.3
        angular_velocity = 1.0


def test_capture_terms_hands_back_scalar_locals_and_keeps_returned_dicts():
    plain = compile_reward(REWARD_1)
    captured = compile_reward(REWARD_1, capture_terms=True)
    a = np.zeros(1)
    assert captured(_View(), a) == plain(_View(), a)  # the same reward value
    assert plain.last_terms is None  # off: the fast path, no terms
    terms = captured.last_terms
    # the scalar locals, without self/action, the literal weight w_velocity or arrays
    assert set(terms) == {"angle", "velocity", "upright", "torque_cost", "balance_bonus", "reward"}
    assert terms["angle"] == 0.3 and terms["balance_bonus"] == 0.0
    import pickle

    again = pickle.loads(pickle.dumps(captured))  # a captured reward stays captured in another process
    again(_View(), a)
    assert again.last_terms == terms
    plain_again = pickle.loads(pickle.dumps(plain))
    plain_again(_View(), a)
    assert plain_again.last_terms is None
    explicit = compile_reward(REWARD_2, capture_terms=True)
    explicit(_View(), a)
    assert set(explicit.last_terms) == {"upright", "hold_bonus", "spin"}  # the code's own dict wins


def test_capture_keeps_the_guard_and_is_invisible_to_reward_code():
    code = "def compute_dense_reward(self, action) -> float:\n    return __t2r_capture__\n"
    with pytest.raises(RewardCodeError) as info:
        compile_reward(code, capture_terms=True)
    assert info.value.error_type == "forbidden"  # dunder names stay refused by the static checks
    code = ("def compute_dense_reward(self, action) -> float:\n"
            "    def inner(x):\n        return x + 1\n"
            "    y = inner(1.0)\n    import os\n    return y\n")
    with pytest.raises(RewardCodeError) as info:
        compile_reward(code, capture_terms=True)
    assert info.value.error_type in ("forbidden", "wrong_package")
    code = ("def compute_dense_reward(self, action) -> float:\n"
            "    def inner(x):\n        return x + 1\n"
            "    y = inner(1.0)\n    if y > 5:\n        return 0.0\n    return y\n")
    fn = compile_reward(code, capture_terms=True)
    assert fn(None, None) == 2.0 and fn.last_terms == {"y": 2.0}  # nested returns untouched


def test_term_recorder_truncates_on_resume(tmp_path):
    from t2r_core.feedback import TermRecorder, read_terms_file

    rec = TermRecorder(tmp_path / "terms.json")
    for steps in (0, 128, 256):
        rec.add({"a": steps, "b": 1.0})
        rec.add({"a": steps + 2, "b": 1.0})
        rec.record(steps)
    rows = read_terms_file(tmp_path / "terms.json")
    assert [r["steps"] for r in rows] == [0, 128, 256]
    assert rows[1]["terms"]["a"] == {"mean": 129.0, "min": 128.0, "max": 130.0, "n": 2}
    again = TermRecorder(tmp_path / "terms.json", keep_until=128)
    assert [r["steps"] for r in again.rows] == [0, 128]
    assert [r["steps"] for r in read_terms_file(tmp_path / "terms.json")] == [0, 128]
    TermRecorder(tmp_path / "terms.json")  # a fresh start forgets them
    assert not (tmp_path / "terms.json").exists()


def test_curve_text_and_choice():
    from t2r_core.feedback import choose_best, curve_text

    text = curve_text([(0, 0.0), (100, 0.5), (200, 1.0)])
    assert text.startswith("0..200 steps ▁▅█ 0% -> 100%")
    recs = [{"j": 1, "state": "done", "success_rate": 0.5, "env_return": -10.0},
            {"j": 2, "state": "done", "success_rate": 0.5, "env_return": -5.0},
            {"j": 3, "state": "failed"}, {"j": 4, "state": "done", "success_rate": 0.2, "env_return": 100.0}]
    assert choose_best(recs)["j"] == 2  # equal success: the higher env return
    assert choose_best([{"j": 1, "state": "failed"}]) is None


def test_auto_feedback_iteration_prompt_carries_per_term_statistics(tmp_path, pendulum):
    session = write_session(tmp_path / "session.json", [REWARD_1, REWARD_2])
    t2r = api(tmp_path, session)
    res = t2r.refine(TASK, iterations=1, auto=True)
    assert res.iteration == 2 and res.state == "done"
    run_dir = res.path
    # per seed, one row of statistics per evaluation point (steps 0, 128, 256)
    rows = json.loads((run_dir / "iter-1" / "seed-0" / "terms.json").read_text())
    assert [r["steps"] for r in rows] == [0, 128, 256]
    assert rows[0]["transitions"] == 200  # one 200-step evaluation episode
    st = rows[-1]["terms"]["upright"]
    assert -1.0 <= st["min"] <= st["mean"] <= st["max"] <= 1.0
    assert rows[0]["terms"]["balance_bonus"] == {"mean": 0.0, "min": 0.0, "max": 0.0, "n": 200}
    rows2 = json.loads((run_dir / "iter-2" / "seed-0" / "terms.json").read_text())
    assert set(rows2[0]["terms"]) == {"upright", "hold_bonus", "spin"}  # the returned dict's terms

    prompt = (run_dir / "iter-2" / "prompt.md").read_text()
    assert "Here is the reward function you wrote last time" in prompt and "balance_bonus" in prompt
    assert "Success rate during training (steps: success, environment return): 0: " in prompt
    for name in ("angle", "velocity", "upright", "torque_cost", "reward"):
        assert f"- {name}: [" in prompt
    assert "Max: " in prompt and "Mean: " in prompt and "Min: " in prompt
    assert "- balance_bonus: [0, 0, 0], Max: 0, Mean: 0, Min: 0 (constant: it never changed)" in prompt
    assert "Terms that stayed constant over training: balance_bonus." in prompt
    assert "The terms balance_bonus stayed constant" in prompt  # the automatic feedback text
    data = json.loads((run_dir / "run.json").read_text())
    assert data["iterations"][1]["automatic"] is True
    html = (run_dir / "report.html").read_text()
    assert "Reward terms" in html and "Automatic feedback" in html and "Reward diff: iteration 1 → 2" in html

    # then a person: Text2Reward.feedback appends iteration 3 (a fresh replay session: its first reply again)
    res3 = t2r.feedback(res.id, text="Hold it at the top.", description="It swings but never stays up.")
    assert res3.iteration == 3 and res3.state == "done"
    prompt3 = (run_dir / "iter-3" / "prompt.md").read_text()
    assert '"hold_bonus": hold_bonus' in prompt3  # iteration 2's code is the previous one now
    assert "What we saw: It swings but never stays up." in prompt3 and "Hold it at the top." in prompt3
    assert "Max: " not in prompt3  # human feedback is the paper's prompt, without the statistics
