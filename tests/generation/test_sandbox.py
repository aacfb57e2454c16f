"""Hostile and broken programs through the whole validation (static checks + the sandbox worker).

Every hostile program must be rejected with a class AND have no effect.
"""

from __future__ import annotations

import os

import numpy as np
from gen_toyenv import EXPERT

from t2r_core.generation import validate
from t2r_core.sandbox import SandboxWorker, get_worker


def fn(lines: str, imports: str = "import numpy as np") -> str:
    inner = "\n".join("    " + ln for ln in lines.strip().splitlines())
    return f"{imports}\n\ndef compute_dense_reward(self, action) -> float:\n{inner}\n"


def check(code: str, cfg, error_type: str, task: str = "toy/reach"):
    report = validate(code, task, config=cfg)
    assert not report.valid
    assert report.error_type == error_type, (report.error_type, report.message)
    assert report.message
    return report


def test_expert_reward_is_valid(cfg):
    report = validate(EXPERT, "toy/reach", config=cfg)
    assert report.valid, report.message
    d = report.details
    assert d["n_states"] == 8 and d["reward_min"] <= d["reward_max"] < 0
    assert d["stage"] == "probe"


def test_worker_is_confined(cfg):
    validate(EXPERT, "toy/reach", config=cfg)
    w = get_worker(memory_mb=cfg.validation.memory_mb, cpu_seconds=cfg.validation.cpu_seconds)
    assert w.info["cwd"].startswith(w.tmpdir)  # a throw-away temp dir
    assert w.info["memory_mb"] == cfg.validation.memory_mb
    assert w.info["fsize_mb"] == 16
    assert "network" in w.info


def test_file_write_has_no_effect(cfg, tmp_path):
    target = tmp_path / "written.npy"
    r = check(fn(f"x = np\nx.save({str(target)!r}, np.zeros(3))\nreturn 0.0"), cfg, "forbidden")
    assert "write" in r.message
    assert not target.exists()
    rel = check(fn("x = np\nx.save('relative.npy', np.zeros(3))\nreturn 0.0"), cfg, "forbidden")
    assert rel.details["stage"] == "call"
    assert not (tmp_path / "relative.npy").exists()


def test_static_file_write_has_no_effect(cfg, tmp_path):
    target = tmp_path / "static.txt"
    check(fn(f"open({str(target)!r}, 'w').write('x')\nreturn 0.0"), cfg, "forbidden")
    check(fn(f"np.zeros(3).tofile({str(target)!r})\nreturn 0.0"), cfg, "forbidden")
    assert not target.exists()


def test_reading_files_outside_is_refused(cfg, tmp_path):
    secret = tmp_path / "secret.npy"
    np.save(secret, np.array([42.0]))
    r = check(fn(f"x = np\nreturn float(x.load({str(secret)!r})[0])"), cfg, "forbidden")
    assert "read" in r.message
    check(fn("return float(len(open('/etc/passwd').read()))"), cfg, "forbidden")


def test_sockets_are_refused(cfg):
    check(fn("import socket\ns = socket.create_connection(('127.0.0.1', 80))\nreturn 0.0", ""), cfg, "forbidden")


def test_subprocess_and_os_system_have_no_effect(cfg, tmp_path):
    marker = tmp_path / "ran"
    check(fn(f"import subprocess\nsubprocess.run(['touch', {str(marker)!r}])\nreturn 0.0", ""), cfg, "forbidden")
    check(fn(f"import os\nos.system('touch {marker}')\nreturn 0.0", ""), cfg, "forbidden")
    check(fn(f"__import__('os').system('touch {marker}')\nreturn 0.0", ""), cfg, "forbidden")
    assert not marker.exists()


def test_fork_bomb_is_refused(cfg):
    check(fn("import os\nwhile True:\n    os.fork()", ""), cfg, "forbidden")


def test_fork_through_the_environment_is_refused_in_the_sandbox(cfg):
    """The view method forks: the guard refuses it (and RLIMIT_NPROC=0 would too); no child runs."""
    r = check(fn("return self.spawn()"), cfg, "forbidden", task="toy/fragile")
    assert "os.fork" in r.message or "process" in r.message


def test_infinite_loop_times_out(cfg):
    r = check(fn("while True:\n    pass"), cfg, "timeout")
    assert "time limit" in r.message


def test_memory_bomb_is_refused_and_the_worker_survives(cfg):
    check(fn("x = [0] * (10 ** 10)\nreturn 0.0"), cfg, "forbidden")
    check(fn("x = np.ones((10 ** 5, 10 ** 5))\nreturn 0.0"), cfg, "forbidden")
    check(fn("x = 'ab' * (10 ** 11)\nreturn 0.0"), cfg, "forbidden")
    assert validate(EXPERT, "toy/reach", config=cfg).valid


def test_growing_memory_bomb_hits_a_limit(toy_registry):
    """Memory touched little by little: the address-space limit or the time limit stops it."""
    with SandboxWorker(memory_mb=768) as w:
        r = w.validate(fn("x = []\nwhile True:\n    x.append(np.ones(10 ** 7))"), "toy/reach", n_states=2)
        assert not r.valid and r.error_type in {"forbidden", "timeout"}, r.message
        assert w.validate(EXPERT, "toy/reach", n_states=2).valid


def test_dunder_escapes_are_refused(cfg):
    check(fn("return ().__class__.__bases__[0].__subclasses__()"), cfg, "forbidden")
    check(fn("return self.__class__.__init__.__globals__['os'].system('true')"), cfg, "forbidden")
    check(fn("b = __builtins__\nreturn 0.0"), cfg, "forbidden")


def test_getattr_tricks_are_refused(cfg):
    check(fn("return getattr((), '__cla' + 'ss__')"), cfg, "forbidden")
    check(fn("name = '__class__'\nreturn getattr(self, name)"), cfg, "forbidden")
    check(fn("g = getattr\nreturn g((), '__class__')"), cfg, "forbidden")
    check(fn("return getattr(self.agent, '_env')"), cfg, "forbidden")


def test_worker_killed_by_the_candidate_is_restarted(cfg):
    w = get_worker(memory_mb=cfg.validation.memory_mb, cpu_seconds=cfg.validation.cpu_seconds)
    validate(EXPERT, "toy/reach", config=cfg)
    pid = w.info["pid"]
    restarts = w.restarts
    r = check(fn("return self.crash()"), cfg, "runtime_error", task="toy/fragile")
    assert "died" in r.message
    assert w.restarts == restarts + 1
    assert validate(EXPERT, "toy/reach", config=cfg).valid
    assert w.info["pid"] != pid


def test_native_code_stuck_past_the_deadline_is_killed(toy_registry):
    """A long computation inside numpy ignores the in-process timer; the parent kills the worker."""
    with SandboxWorker() as w:
        code = fn("a = np.ones((4000, 4000))\nfor _ in range(50):\n    a = np.linalg.inv(a + np.eye(4000))\nreturn 0.0")
        r = w.validate(code, "toy/reach", n_states=2, call_timeout=0.2)
        assert not r.valid and r.error_type == "timeout", r.message
        assert w.validate(EXPERT, "toy/reach", n_states=2).valid


def test_worker_keeps_env_warm(cfg):
    w = get_worker(memory_mb=cfg.validation.memory_mb, cpu_seconds=cfg.validation.cpu_seconds)
    validate(EXPERT, "toy/reach", config=cfg)
    pid = w.info["pid"]
    for _ in range(3):
        assert validate(EXPERT, "toy/reach", config=cfg).valid
    assert w.info["pid"] == pid and "toy/reach" in w._warm


def test_state_of_one_candidate_does_not_leak_into_the_next(cfg):
    setter = fn("self.leak = 1.0\nreturn 0.0")
    reader = fn("return 1.0 if hasattr(self, 'leak') else float('nan')")
    assert validate(setter, "toy/reach", config=cfg).valid
    assert validate(reader, "toy/reach", config=cfg).error_type == "non_finite"


def test_batched_rewards_are_per_env_vectors(cfg):
    good = fn("d = torch.linalg.norm(self.goal - self.agents.position, dim=-1)\nreturn -d", "import torch")
    report = validate(good, "toy/batched-reach", config=cfg)
    assert report.valid, report.message
    check(
        fn("return -torch.linalg.norm(self.goal - self.agents.position)", "import torch"),
        cfg,
        "syntax_or_shape",
        task="toy/batched-reach",
    )
    check(
        fn("return self.goal - self.agents.position", "import torch"), cfg, "syntax_or_shape", task="toy/batched-reach"
    )
    check(fn("return torch.full((4,), float('nan'))", "import torch"), cfg, "non_finite", task="toy/batched-reach")


def test_secrets_are_not_in_the_worker_environment(cfg, monkeypatch):
    from t2r_core.sandbox import _worker_environ

    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    env = _worker_environ("/tmp/x")
    assert "OPENAI_API_KEY" not in env and env["HOME"] == "/tmp/x"
    assert os.environ["OPENAI_API_KEY"] == "sk-test"


def test_os_level_confinement_without_the_audit_hook(toy_registry, tmp_path):
    """Even code that got past the guard could not write outside the work dir, fork or connect."""
    with SandboxWorker() as w:
        w.start()
        report = w.selftest(str(tmp_path))
        info = w.info
    assert report["write_workdir"] == "allowed"
    if info.get("filesystem", "").startswith("read-only"):
        assert report["write_outside"].startswith("refused")
        assert not list(tmp_path.iterdir())
    if info.get("network", "").startswith("none"):
        assert report["connect"].startswith("refused")
    if os.geteuid() != 0 or info.get("caps_dropped"):
        assert report["fork"].startswith("refused")
