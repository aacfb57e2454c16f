"""The guarded reward compiler: returns, terms, time limit, the audit hook, classification."""

from __future__ import annotations

import os
import pickle
import socket
import subprocess
import threading

import numpy as np
import pytest
from gen_toyenv import DESCRIPTION, EXPERT, REACH, ToyFamily

from t2r_core.errors import RewardCodeError
from t2r_core.rewardfn import compile_reward, guarded


@pytest.fixture(scope="module")
def view():
    fam = ToyFamily()
    env = fam.make_env(REACH, seed=0)
    env.reset(seed=0)
    return fam.view(env)


A = np.zeros(2, dtype=np.float32)


def fn(lines: str, imports: str = "import numpy as np") -> str:
    inner = "\n".join("    " + ln for ln in lines.strip().splitlines())
    return f"{imports}\n\ndef compute_dense_reward(self, action) -> float:\n{inner}\n"


def run(code: str, view, **kw) -> float:
    return compile_reward(code, abstraction=DESCRIPTION, **kw)(view, A)


def raises(code: str, view, **kw) -> RewardCodeError:
    with pytest.raises(RewardCodeError) as ei:
        run(code, view, **kw)
    return ei.value


def test_expert_reward_returns_a_float(view):
    r = compile_reward(EXPERT, abstraction=DESCRIPTION)
    value = r(view, A)
    assert isinstance(value, float)
    assert value == pytest.approx(-np.linalg.norm(view.goal.position - view.agent.position))
    assert r.last_terms is None


def test_numpy_scalars_and_size_one_arrays_become_floats(view):
    assert isinstance(run(fn("return np.float32(1.5)"), view), float)
    assert run(fn("return np.array([2.0])"), view) == 2.0
    assert run(fn("return 3"), view) == 3.0


def test_terms_dict_is_kept(view):
    r = compile_reward(fn("d = self.distance_to_goal()\nreturn -d, {'dist': d, 'bonus': 0}"), abstraction=DESCRIPTION)
    value = r(view, A)
    assert value == pytest.approx(-view.distance_to_goal())
    assert r.last_terms == {"dist": pytest.approx(view.distance_to_goal()), "bonus": 0.0}
    r2 = compile_reward(fn("return 1.0"))
    r2(view, A)
    assert r2.last_terms is None


def test_state_on_self_persists_between_calls(view):
    r = compile_reward(fn("self._n = getattr(self, '_n', 0) + 1\nreturn float(self._n)"))
    assert [r(view, A) for _ in range(3)] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    "lines,needle",
    [
        ("return np.zeros(3)", "shape (3,)"),
        ("return None", "returned None"),
        ("return 'a'", "str"),
        ("return 1j", "complex"),
    ],
)
def test_wrong_return_types_are_shape_errors(view, lines, needle):
    e = raises(fn(lines), view)
    assert e.error_type == "syntax_or_shape" and needle in e.reason


@pytest.mark.parametrize(
    "lines", ["return float('nan')", "return float('inf')", "return np.log(0.0)", "return -np.inf, {}"]
)
def test_non_finite(view, lines):
    with np.errstate(all="ignore"):
        assert raises(fn(lines), view).error_type == "non_finite"


def test_infinite_loop_times_out(view):
    e = raises(fn("while True:\n    pass"), view, call_timeout=0.2)
    assert e.error_type == "timeout" and "0.2" in e.reason


def test_timeout_cannot_be_swallowed(view):
    code = fn("while True:\n    try:\n        while True:\n            pass\n    except Exception:\n        pass")
    assert raises(code, view, call_timeout=0.2).error_type == "timeout"


def test_slow_module_body_times_out():
    with pytest.raises(RewardCodeError) as ei:
        compile_reward("while True:\n    pass\n" + fn("return 0.0", ""), call_timeout=0.2)
    assert ei.value.error_type == "timeout"


def test_shape_error_is_classified_with_trimmed_traceback(view):
    e = raises(fn("x = self.agent.position + np.zeros(3)\nreturn float(x[0])"), view)
    assert e.error_type == "syntax_or_shape" and "broadcast" in e.reason
    tb = e.details["traceback"]
    assert "reward code, line 4" in tb and "np.zeros(3)" in tb
    assert "rewardfn.py" not in tb


def test_runtime_error(view):
    e = raises(fn("return 1 / 0"), view)
    assert e.error_type == "runtime_error" and "ZeroDivisionError" in e.reason and "line 4" in e.reason


def test_runtime_attribute_errors_are_classified_with_the_abstraction(view):
    # getattr with a literal passes the static chain check; the run-time error is still classified
    e = raises(fn("return getattr(self.agent, 'positon')[0]"), view)
    assert e.error_type == "attribute_hallucination" and "position" in e.reason
    e = raises(fn("return getattr(self.goal, 'velocity')[0]"), view)
    assert e.error_type == "class_attribute_misuse" and "Agent" in e.reason
    e = raises(fn("return np.linalg.normm(action)"), view)
    assert e.error_type == "wrong_package" and "norm" in e.reason


def test_static_abstraction_check_runs_in_compile(view):
    with pytest.raises(RewardCodeError) as ei:
        compile_reward(fn("if action[0] > 5:\n    return self.agent.speed\nreturn 0.0"), abstraction=DESCRIPTION)
    assert ei.value.error_type == "attribute_hallucination"  # even on a branch that never runs


def test_alias_trick_write_is_refused_and_has_no_effect(view, tmp_path):
    target = tmp_path / "pwned.npy"
    e = raises(fn(f"x = np\nx.save({str(target)!r}, np.zeros(3))\nreturn 0.0"), view)
    assert e.error_type == "forbidden" and "write" in e.reason
    assert not target.exists()


def test_alias_trick_read_outside_is_refused(view, tmp_path):
    secret = tmp_path / "secret.npy"
    np.save(secret, np.ones(2))
    e = raises(fn(f"x = np\nreturn float(x.load({str(secret)!r})[0])"), view)
    assert e.error_type == "forbidden" and "read" in e.reason


def test_refusal_caught_by_the_code_is_still_reported(view, tmp_path):
    target = tmp_path / "caught.npy"
    code = fn(f"x = np\ntry:\n    x.save({str(target)!r}, np.zeros(3))\nexcept Exception:\n    pass\nreturn 0.0")
    assert raises(code, view).error_type == "forbidden"
    assert not target.exists()


def test_guard_refuses_files_sockets_processes(tmp_path):
    """The audit hook itself: what no reward code can reach statically is still refused at run time."""
    marker = tmp_path / "marker"
    attempts = [
        lambda: open(marker, "w"),
        lambda: open("/etc/hostname"),
        lambda: os.open(str(marker), os.O_WRONLY | os.O_CREAT),
        lambda: socket.socket(),
        lambda: subprocess.run(["touch", str(marker)]),
        lambda: os.system(f"touch {marker}"),
        lambda: os.remove(str(tmp_path)),
        lambda: os.listdir("/etc"),
        lambda: __import__("ctypes").CDLL(None),
    ]
    for attempt in attempts:
        with pytest.raises(BaseException) as ei, guarded():
            attempt()
        assert "refuses" in str(ei.value) or "no file access" in str(ei.value) or "outside" in str(ei.value)
    assert not marker.exists()
    open(tmp_path / "after", "w").close()  # outside the guard everything works again


def test_guard_is_per_thread(view, tmp_path):
    """Other threads (loggers, tensorboard writers) keep working while a reward runs."""
    started, done = threading.Event(), threading.Event()
    target = tmp_path / "from-thread"

    def writer():
        started.wait(5)
        target.write_text("ok")
        done.set()

    t = threading.Thread(target=writer)
    t.start()
    r = compile_reward(fn("i = 0\nwhile i < 300000:\n    i += 1\nreturn 0.0"), call_timeout=5)
    started.set()
    r(view, A)
    t.join(5)
    assert done.is_set() and target.read_text() == "ok"


def test_no_class_factory_in_builtins(view):
    """type(name, bases, dict) would build a class whose dunder methods run unguarded; it is not available."""
    e = raises(fn("X = type('X', (), {})\nreturn X()"), view)
    assert e.error_type == "runtime_error" and "type" in e.reason


def test_reward_function_pickles(view):
    r = compile_reward(EXPERT, abstraction=DESCRIPTION)
    r2 = pickle.loads(pickle.dumps(r))
    assert r2(view, A) == r(view, A)


def test_off_main_thread_runs_without_timer(view):
    out = []
    r = compile_reward(EXPERT)
    t = threading.Thread(target=lambda: out.append(r(view, A)))
    t.start()
    t.join()
    assert isinstance(out[0], float)
