"""The sandbox: a warm worker process that probes reward candidates on real env states.

The parent (:class:`SandboxWorker`) starts ``python -m t2r_core.sandbox`` and
speaks JSON lines over its stdin/stdout. The worker

- runs in a throw-away temp directory (its cwd and ``HOME``), with secrets
  (``*KEY*``, ``*TOKEN*``, ``*SECRET*``, ``*PASSWORD*``) removed from its environment;
- limits itself with ``RLIMIT_AS`` (memory), ``RLIMIT_CPU`` (per request),
  ``RLIMIT_FSIZE`` and ``RLIMIT_CORE``; while a candidate runs, ``RLIMIT_NPROC``
  is 0 so no process or thread can be started (as root it first moves its real
  uid to ``nobody`` and drops ``CAP_SYS_ADMIN``/``CAP_SYS_RESOURCE`` so that the
  limit applies);
- enters a new network namespace when it may (no network at all), and in any case
  refuses sockets through the reward guard's audit hook;
- caches one env per task, builds a fresh view per candidate, and calls the
  reward on ``n_states`` consecutive states of a random-action rollout.

Before each phase the worker reports progress; the parent gives each phase
a deadline (env creation, module load, each reward call). A worker that
misses one, or dies (memory, CPU limit, a crash), is killed with its process
group and restarted on the next request; the candidate is reported with a
classified error.
"""

from __future__ import annotations

import atexit
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from typing import Any

from t2r_core.protocols import ValidationReport

__all__ = ["SandboxWorker", "get_worker", "shutdown_workers", "sandbox_session"]

_SECRET_WORDS = ("KEY", "TOKEN", "SECRET", "PASSWORD", "CREDENTIAL", "AUTH")
ENV_SETUP_S = 120.0  # deadline to build an env the first time
_STARTUP_S = 120.0


def _worker_environ(home: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not any(w in k.upper() for w in _SECRET_WORDS)}
    env.update(
        HOME=home,
        TMPDIR=home,
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        PYTHONDONTWRITEBYTECODE="1",
        PYTHONPATH=os.pathsep.join(os.path.abspath(p) for p in sys.path if p),
    )
    env.setdefault("MUJOCO_GL", "egl")
    return env


_PHASE_WHAT = {
    "env": "building the environment",
    "load": "loading the reward module",
    "call": "a call of compute_dense_reward",
    "step": "stepping the environment",
}


def _signal_name(rc: int) -> str:
    try:
        return signal.Signals(-rc).name
    except (ValueError, TypeError):
        return f"signal {-rc}"


class SandboxWorker:
    """A warm sandbox process (started on first use, restarted after it dies).

    ``extra_plugins`` are ``(name, module_name)`` pairs of in-process plugins the
    worker must load too (tests); by default those of the current registry.
    """

    def __init__(
        self,
        *,
        memory_mb: int = 4096,
        cpu_seconds: int = 30,
        extra_plugins: Sequence[tuple[str, str]] | None = None,
    ) -> None:
        self.memory_mb = memory_mb
        self.cpu_seconds = cpu_seconds
        self.extra_plugins = list(extra_plugins) if extra_plugins is not None else _registry_extra_plugins()
        self.proc: subprocess.Popen[bytes] | None = None
        self.tmpdir: str | None = None
        self.info: dict[str, Any] = {}
        self.restarts = 0
        self._buf = b""
        self._eof = False
        self._stderr: Any = None
        self._warm: set[str] = set()
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ process
    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self) -> None:
        """Start the worker and wait until it is ready."""
        if self.alive:
            return
        self.tmpdir = tempfile.mkdtemp(prefix="t2r-sandbox-")
        os.chmod(self.tmpdir, 0o777)
        self._stderr = tempfile.TemporaryFile()
        init = {
            "memory_mb": self.memory_mb,
            "cpu_seconds": self.cpu_seconds,
            "extra_plugins": self.extra_plugins,
            "sys_path": [os.path.abspath(p) for p in sys.path if p],
        }
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "t2r_core.sandbox"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            cwd=self.tmpdir,
            env=_worker_environ(self.tmpdir),
            start_new_session=True,
            close_fds=True,
        )
        self._buf = b""
        self._warm = set()
        assert self.proc.stdin is not None
        self.proc.stdin.write((json.dumps(init) + "\n").encode())
        self.proc.stdin.flush()
        msg = self._read(time.monotonic() + _STARTUP_S)
        if msg is None or not msg.get("ready"):
            tail = self._stderr_tail()
            self.close()
            raise RuntimeError(f"the sandbox worker did not start: {msg or 'no answer'}\n{tail}")
        self.info = msg

    def close(self) -> None:
        """Stop the worker (its whole process group) and remove its temp dir."""
        proc, self.proc = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                try:
                    assert proc.stdin is not None
                    proc.stdin.write(b'{"op": "shutdown"}\n')
                    proc.stdin.flush()
                    proc.wait(timeout=2)
                except Exception:
                    pass
            if proc.poll() is None:
                self._kill(proc)
            for f in (proc.stdin, proc.stdout):
                try:
                    if f is not None:
                        f.close()
                except Exception:
                    pass
        if self._stderr is not None:
            try:
                self._stderr.close()
            except Exception:
                pass
            self._stderr = None
        if self.tmpdir:
            shutil.rmtree(self.tmpdir, ignore_errors=True)
            self.tmpdir = None

    @staticmethod
    def _kill(proc: subprocess.Popen[bytes]) -> None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            try:
                proc.kill()
            except ProcessLookupError:
                pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass

    def __enter__(self) -> SandboxWorker:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _stderr_tail(self, n: int = 2000) -> str:
        f = self._stderr
        if f is None:
            return ""
        try:
            f.flush()
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - n))
            return f.read().decode(errors="replace")
        except Exception:
            return ""

    def _read(self, deadline: float) -> dict[str, Any] | None:
        """The next JSON message, or None on deadline / EOF (``self._eof`` tells which)."""
        self._eof = False
        assert self.proc is not None and self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            r, _, _ = select.select([fd], [], [], left)
            if not r:
                return None
            chunk = os.read(fd, 65536)
            if not chunk:
                self._eof = True
                return None
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        try:
            return json.loads(line)
        except ValueError:
            return {"event": "garbage", "text": line[:200].decode(errors="replace")}

    # ------------------------------------------------------------------ requests
    def validate(
        self,
        code: str,
        task_id: str,
        *,
        n_states: int = 16,
        call_timeout: float = 1.0,
        seed: int = 0,
    ) -> ValidationReport:
        """Probe ``code`` on ``n_states`` states of ``task_id``'s env in the worker."""
        with self._lock:
            if not self.alive:
                if self.proc is not None:
                    self.close()
                    self.restarts += 1
                self.start()
            req = {
                "op": "validate",
                "code": code,
                "task": task_id,
                "n_states": n_states,
                "call_timeout": call_timeout,
                "seed": seed,
            }
            assert self.proc is not None and self.proc.stdin is not None
            try:
                self.proc.stdin.write((json.dumps(req) + "\n").encode())
                self.proc.stdin.flush()
            except (BrokenPipeError, OSError):
                return self._died("before the request", call_timeout)
            phase = "env"
            deadline = time.monotonic() + (ENV_SETUP_S if task_id not in self._warm else 30.0)
            while True:
                msg = self._read(deadline)
                if msg is None:
                    if not self._eof and self.alive:  # missed a deadline: kill it, it restarts on the next request
                        self._kill(self.proc)
                        return self._timed_out(phase, call_timeout)
                    return self._died(phase, call_timeout)
                event = msg.get("event")
                if event == "result":
                    self._warm.add(task_id)
                    return ValidationReport(
                        valid=bool(msg["valid"]),
                        error_type=msg.get("error_type"),
                        message=msg.get("message", ""),
                        details=msg.get("details", {}),
                    )
                if event == "phase":
                    phase = msg.get("phase", phase)
                    if phase == "load":
                        self._warm.add(task_id)
                        deadline = time.monotonic() + 2 * max(1.0, call_timeout) + 5.0
                    elif phase == "call":
                        deadline = time.monotonic() + call_timeout * 2 + 3.0
                    elif phase == "step":
                        deadline = time.monotonic() + 30.0

    def selftest(self, outside: str = "/tmp") -> dict[str, Any]:
        """Ask the worker what the OS refuses it (without the audit hook): writes outside, fork, connect."""
        with self._lock:
            if not self.alive:
                self.start()
            assert self.proc is not None and self.proc.stdin is not None
            self.proc.stdin.write((json.dumps({"op": "selftest", "outside": outside}) + "\n").encode())
            self.proc.stdin.flush()
            msg = self._read(time.monotonic() + 30)
            return dict(msg.get("details", {})) if msg else {}

    def _timed_out(self, phase: str, call_timeout: float) -> ValidationReport:
        self.restarts += 1
        self.close()
        what = _PHASE_WHAT.get(phase, phase)
        if phase in {"load", "call"}:
            return ValidationReport(
                False,
                "timeout",
                f"{what} did not finish within its time limit ({call_timeout:g} s per call) and the sandbox "
                "process was killed (a long computation inside native code?)",
                {"phase": phase, "limit_s": call_timeout},
            )
        return ValidationReport(
            False,
            "runtime_error",
            f"the sandbox did not answer while {what}; it was restarted",
            {"phase": phase, "stderr": self._last_tail},
        )

    _last_tail = ""

    def _died(self, phase: str, call_timeout: float) -> ValidationReport:
        proc = self.proc
        rc = proc.wait(timeout=5) if proc is not None else None
        tail = self._stderr_tail()
        self._last_tail = tail
        self.restarts += 1
        self.close()
        if rc is not None and rc < 0 and -rc == getattr(signal, "SIGXCPU", -999):
            return ValidationReport(
                False,
                "timeout",
                f"the candidate exceeded the sandbox CPU-time limit ({self.cpu_seconds} s) and was stopped",
                {"phase": phase, "signal": "SIGXCPU"},
            )
        if "MemoryError" in tail or (rc is not None and rc < 0 and -rc == signal.SIGKILL):
            return ValidationReport(
                False,
                "forbidden",
                f"the candidate exhausted the sandbox memory limit ({self.memory_mb} MiB) and the sandbox process died",
                {"phase": phase, "exit": rc, "stderr": tail[-800:]},
            )
        how = _signal_name(rc) if rc is not None and rc < 0 else f"exit code {rc}"
        during = {"call": "running compute_dense_reward", "load": "loading the reward module"}.get(
            phase, _PHASE_WHAT.get(phase, phase)
        )
        return ValidationReport(
            False,
            "runtime_error",
            f"the sandbox process died while {during} ({how}); the candidate crashed it",
            {"phase": phase, "exit": rc, "stderr": tail[-800:]},
        )


def _registry_extra_plugins() -> list[tuple[str, str]]:
    """In-process plugins of the current registry that the worker can import by module name."""
    try:
        from t2r_core import plugins

        reg = plugins._registry
        if reg is None:
            return []
        out = []
        for name, info in reg.plugins.items():
            if info.distribution != "(in-process)":
                continue
            mod = reg.pm.get_plugin(name)
            modname = getattr(mod, "__name__", None)
            if isinstance(modname, str) and modname != "__main__":
                out.append((name, modname))
        return out
    except Exception:
        return []


_workers: dict[tuple[Any, ...], SandboxWorker] = {}
_workers_lock = threading.Lock()


def get_worker(*, memory_mb: int = 4096, cpu_seconds: int = 30) -> SandboxWorker:
    """The shared warm worker for these limits (and the registry's in-process plugins)."""
    extra = tuple(_registry_extra_plugins())
    key = (memory_mb, cpu_seconds, extra)
    with _workers_lock:
        w = _workers.get(key)
        if w is None:
            w = SandboxWorker(memory_mb=memory_mb, cpu_seconds=cpu_seconds, extra_plugins=list(extra))
            _workers[key] = w
        return w


def shutdown_workers() -> None:
    """Stop every shared worker (also registered with atexit)."""
    with _workers_lock:
        for w in _workers.values():
            w.close()
        _workers.clear()


atexit.register(shutdown_workers)


def _forget_workers_in_child() -> None:
    """A forked child must not talk to (or stop) its parent's workers; it starts its own when needed."""
    for w in _workers.values():
        w.proc = None
        w.tmpdir = None
        w._stderr = None
    _workers.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_workers_in_child)


class sandbox_session:
    """Context manager that stops the shared workers when the block ends."""

    def __enter__(self) -> sandbox_session:
        return self

    def __exit__(self, *exc: Any) -> None:
        shutdown_workers()


# =============================================================================== the worker
class _Proto:
    def __init__(self) -> None:
        # the protocol keeps the real stdout; everything else printing goes to stderr
        self.out = os.fdopen(os.dup(1), "w", buffering=1)
        os.dup2(2, 1)
        sys.stdout = sys.stderr

    def send(self, **msg: Any) -> None:
        self.out.write(json.dumps(msg, default=_json_default) + "\n")
        self.out.flush()


def _json_default(o: Any) -> Any:
    try:
        return float(o)
    except Exception:
        return str(o)


def _read_only_filesystem(libc: Any, workdir: str) -> str:
    """In a private mount namespace, make every mount read-only except ``workdir`` (best effort)."""
    ms_rdonly, ms_remount, ms_bind, ms_rec, ms_private = 1, 32, 4096, 16384, 1 << 18
    if libc.unshare(0x00020000) != 0:  # CLONE_NEWNS
        return "audit hook only"
    if libc.mount(None, b"/", None, ms_rec | ms_private, None) != 0:
        return "audit hook only"
    wd = os.fsencode(os.path.realpath(workdir))
    if libc.mount(wd, wd, None, ms_bind, None) != 0:
        return "audit hook only"
    failed = []
    with open("/proc/self/mounts") as f:
        points = [line.split()[1].replace("\\040", " ") for line in f if line.strip()]
    for mp in points:
        if os.fsencode(mp) == wd:
            continue
        if libc.mount(None, os.fsencode(mp), None, ms_remount | ms_bind | ms_rdonly, None) != 0:
            failed.append(mp)
    os.chdir(os.path.realpath(workdir))  # the cwd must be the new (writable) mount, not the directory below it
    if "/" in failed:
        return "audit hook only"
    return "read-only except the work dir" + (f" (still writable: {', '.join(failed)})" if failed else "")


def _harden(memory_mb: int, workdir: str) -> dict[str, Any]:
    """Best-effort OS-level confinement of the worker; returns what is in force."""
    import resource

    state: dict[str, Any] = {}
    try:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (16 << 20, 16 << 20))
        state["fsize_mb"] = 16
    except (ValueError, OSError):
        pass
    try:
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ValueError, OSError):
        pass
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        clone_newnet, clone_newuser = 0x40000000, 0x10000000
        if libc.unshare(clone_newnet) == 0 or libc.unshare(clone_newuser | clone_newnet) == 0:
            state["network"] = "none (new network namespace)"
        else:
            state["network"] = "audit hook only"
        state["filesystem"] = _read_only_filesystem(libc, workdir)
        if os.geteuid() == 0:
            # NPROC does not bind root: move the real uid to nobody and drop the exempting capabilities
            os.setresuid(65534, 0, 0)

            class _Hdr(ctypes.Structure):
                _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

            class _Data(ctypes.Structure):
                _fields_ = [
                    ("effective", ctypes.c_uint32),
                    ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32),
                ]

            hdr = _Hdr(0x20080522, 0)
            data = (_Data * 2)()
            if libc.capget(ctypes.byref(hdr), data) == 0:
                mask = ~((1 << 21) | (1 << 24)) & 0xFFFFFFFF  # CAP_SYS_ADMIN, CAP_SYS_RESOURCE
                data[0].effective &= mask
                data[0].permitted &= mask
                state["caps_dropped"] = libc.capset(ctypes.byref(hdr), data) == 0
    except Exception as exc:  # pragma: no cover - platform dependent
        state["harden_error"] = f"{type(exc).__name__}: {exc}"
    try:
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        limit = memory_mb << 20
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        state["memory_mb"] = memory_mb
    except (ValueError, OSError):
        pass
    return state


class _Limits:
    """Per-request CPU limit and the no-new-process limit around candidate code."""

    def __init__(self, cpu_seconds: int) -> None:
        import resource

        self.resource = resource
        self.cpu_seconds = cpu_seconds
        self.nproc_hard = resource.getrlimit(resource.RLIMIT_NPROC)[1]
        self.nproc_soft = resource.getrlimit(resource.RLIMIT_NPROC)[0]

    def arm_cpu(self) -> None:
        r = self.resource
        used = r.getrusage(r.RUSAGE_SELF)
        total = int(used.ru_utime + used.ru_stime) + 1
        hard = r.getrlimit(r.RLIMIT_CPU)[1]
        soft = total + self.cpu_seconds
        if hard != r.RLIM_INFINITY:
            soft = min(soft, hard)
        try:
            r.setrlimit(r.RLIMIT_CPU, (soft, hard))
        except (ValueError, OSError):
            pass

    def no_processes(self) -> None:
        try:
            self.resource.setrlimit(self.resource.RLIMIT_NPROC, (0, self.nproc_hard))
        except (ValueError, OSError):
            pass

    def processes_ok(self) -> None:
        try:
            self.resource.setrlimit(self.resource.RLIMIT_NPROC, (self.nproc_soft, self.nproc_hard))
        except (ValueError, OSError):
            pass


def _sample_action(env: Any) -> Any:
    return env.action_space.sample()


def _probe(proto: _Proto, req: dict[str, Any], envs: dict[str, Any], limits: _Limits) -> dict[str, Any]:
    """Validate one candidate; returns the result message."""
    import math

    import numpy as np

    from t2r_core.errors import RewardCodeError
    from t2r_core.plugins import get_registry
    from t2r_core.rewardfn import compile_reward

    task_id = req["task"]
    n_states = int(req.get("n_states", 16))
    call_timeout = float(req.get("call_timeout", 1.0))
    seed = int(req.get("seed", 0))
    entry = envs.get(task_id)
    if entry is None:
        task, abstraction = get_registry().task(task_id)
        env = abstraction.make_env(task, seed=seed)
        entry = envs[task_id] = (task, abstraction, env, abstraction.describe(task))
    task, abstraction, env, description = entry
    batched = bool(task.batched)
    num_envs = getattr(env, "num_envs", None) or getattr(getattr(env, "unwrapped", env), "num_envs", None)
    proto.send(event="phase", phase="step")
    env.reset(seed=seed)
    try:
        env.action_space.seed(seed)
    except Exception:
        pass
    view = abstraction.view(env)  # a fresh view: no state left by earlier candidates
    proto.send(event="phase", phase="load")
    limits.arm_cpu()
    limits.no_processes()
    try:
        try:
            reward = compile_reward(req["code"], batched=batched, call_timeout=call_timeout, abstraction=description)
        except RewardCodeError as exc:
            return _fail(exc, stage="load")
        values: list[float] = []
        times: list[float] = []
        term_names: set[str] = set()
        for i in range(n_states):
            action = _sample_action(env)
            limits.processes_ok()
            _, _, terminated, truncated, _ = env.step(action)
            limits.no_processes()
            proto.send(event="phase", phase="call", i=i)
            t0 = time.perf_counter()
            try:
                value = reward(view, action)
            except RewardCodeError as exc:
                return _fail(exc, stage="call", state=i)
            times.append(time.perf_counter() - t0)
            if times[-1] > call_timeout:
                return {
                    "valid": False,
                    "error_type": "timeout",
                    "message": f"a call of compute_dense_reward took {times[-1]:.2f} s (limit {call_timeout:g} s)",
                    "details": {"state": i, "limit_s": call_timeout},
                }
            if batched:
                arr = np.asarray(value.detach().cpu().numpy() if hasattr(value, "detach") else value, dtype=float)
                if num_envs and arr.shape != (num_envs,):
                    return {
                        "valid": False,
                        "error_type": "syntax_or_shape",
                        "message": f"a batched reward must have shape ({num_envs},) (one per env), got {arr.shape}",
                        "details": {"state": i, "shape": list(arr.shape)},
                    }
                values.extend(float(x) for x in arr)
            else:
                values.append(float(value))
            if reward.last_terms:
                term_names.update(reward.last_terms)
            if np.any(np.asarray(terminated)) or np.any(np.asarray(truncated)):
                limits.processes_ok()
                env.reset()
                limits.no_processes()
        details = {
            "n_states": n_states,
            "reward_min": min(values),
            "reward_max": max(values),
            "reward_mean": sum(values) / len(values),
            "reward_constant": bool(max(values) - min(values) < 1e-12),
            "terms": sorted(term_names),
            "call_ms_mean": 1000 * sum(times) / len(times),
            "call_ms_max": 1000 * max(times),
        }
        if not all(math.isfinite(v) for v in values):
            return {"valid": False, "error_type": "non_finite", "message": "non-finite reward", "details": details}
        return {"valid": True, "error_type": None, "message": "ok", "details": details}
    finally:
        limits.processes_ok()


def _fail(exc: Any, **extra: Any) -> dict[str, Any]:
    details = {k: v for k, v in exc.details.items() if k != "error_type"}
    details.update(extra)
    return {"valid": False, "error_type": exc.error_type, "message": exc.reason, "details": details}


def _selftest(limits: _Limits, outside: str) -> dict[str, Any]:
    """What the OS refuses the worker without the audit hook (a write outside the work dir, a process, a socket)."""
    import socket

    out: dict[str, Any] = {}
    target = os.path.join(outside, f"t2r-selftest-{os.getpid()}")
    try:
        with open(target, "w") as f:
            f.write("x")
        os.unlink(target)
        out["write_outside"] = "allowed"
    except OSError as exc:
        out["write_outside"] = f"refused: {exc.strerror}"
    try:
        with open("selftest-inside", "w") as f:
            f.write("x")
        os.unlink("selftest-inside")
        out["write_workdir"] = "allowed"
    except OSError as exc:
        out["write_workdir"] = f"refused: {exc.strerror}"
    limits.no_processes()
    try:
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            os._exit(0)
        os.waitpid(pid, 0)
        out["fork"] = "allowed"
    except OSError as exc:
        out["fork"] = f"refused: {exc.strerror}"
    finally:
        limits.processes_ok()
    try:
        s = socket.create_connection(("127.0.0.1", 9), timeout=1)
        s.close()
        out["connect"] = "allowed"
    except OSError as exc:
        out["connect"] = f"refused: {exc.strerror or exc}"
    return {"valid": True, "error_type": None, "message": "selftest", "details": out}


def _worker_main() -> None:  # pragma: no cover - runs in the child process
    proto = _Proto()
    init = json.loads(sys.stdin.readline())
    for p in init.get("sys_path", []):
        if p not in sys.path:
            sys.path.append(p)
    state = _harden(int(init.get("memory_mb", 4096)), os.getcwd())
    # trusted imports first, so candidates find the allowed modules loaded
    import math  # noqa: F401

    import numpy  # noqa: F401

    try:
        import scipy.spatial.distance  # noqa: F401
        import scipy.spatial.transform  # noqa: F401
    except ImportError:
        pass
    try:
        import transforms3d  # noqa: F401
        import transforms3d.euler  # noqa: F401
        import transforms3d.quaternions  # noqa: F401
    except ImportError:
        pass
    import importlib

    from t2r_core import plugins, rewardfn

    rewardfn.start_timer()  # its watchdog thread must exist before candidates run with RLIMIT_NPROC = 0

    extra = []
    for name, modname in init.get("extra_plugins", []):
        try:
            extra.append((name, importlib.import_module(modname)))
        except Exception as exc:
            print(f"sandbox: cannot import plugin {modname}: {exc}", file=sys.stderr)
    if extra:
        plugins._registry = plugins.Registry(plugins._allow_from_env(), extra_plugins=extra)
    limits = _Limits(int(init.get("cpu_seconds", 30)))
    envs: dict[str, Any] = {}
    proto.send(ready=True, pid=os.getpid(), cwd=os.getcwd(), **state)
    for line in sys.stdin:
        try:
            req = json.loads(line)
        except ValueError:
            continue
        op = req.get("op")
        if op == "shutdown":
            break
        if op == "ping":
            proto.send(event="pong")
            continue
        if op == "selftest":
            proto.send(event="result", **_selftest(limits, req.get("outside", "/tmp")))
            continue
        if op == "validate":
            try:
                result = _probe(proto, req, envs, limits)
            except Exception as exc:
                import traceback

                from t2r_core.errors import T2RError, UnknownNameError

                if isinstance(exc, UnknownNameError):
                    msg = (
                        f"the sandbox process does not know task {req.get('task')!r}: its plugin must be importable "
                        "in a fresh process (an installed distribution, or an in-process plugin module on sys.path)"
                    )
                elif isinstance(exc, T2RError):
                    msg = exc.message
                else:
                    msg = f"the sandbox could not probe the task: {type(exc).__name__}: {exc}"
                result = {
                    "valid": False,
                    "error_type": "runtime_error",
                    "message": msg,
                    "details": {"traceback": traceback.format_exc(limit=-4), "stage": "env"},
                }
            proto.send(event="result", **result)
    for entry in envs.values():
        try:
            entry[2].close()
        except Exception:
            pass


if __name__ == "__main__":  # pragma: no cover
    _worker_main()
