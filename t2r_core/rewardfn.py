"""Compile untrusted reward code into a guarded, fast callable.

``compile_reward(code)`` runs the static checks (:mod:`t2r_core.checks`),
executes the module with restricted builtins and a guarded ``__import__``
that admits only the allow-list, and returns a :class:`RewardFunction`.

While reward code runs (module body and every call), a process-wide audit
hook (installed once; its on/off state lives in a closure the code cannot
reach) refuses file opens outside the Python library, writes, sockets,
subprocesses, ``os.system``/``exec``/``fork``/``spawn``, imports outside the
allow-list, ``ctypes`` and frame introspection, with a ``forbidden``
:class:`~t2r_core.errors.RewardCodeError`. The guard is per thread: other
threads (loggers, tensorboard writers) are unaffected. On the main thread a
call is limited to ``call_timeout`` seconds (a watchdog thread raises in the
main thread through the SIGALRM handler once the deadline has passed).

Failures are classified into :data:`t2r_core.protocols.ERROR_TYPES`; with an
``abstraction`` (the task's description) attribute errors say which names
exist and on which class.
"""

from __future__ import annotations

import _thread
import builtins as _builtins
import os
import signal
import sys
import threading
import time
from _thread import get_ident as _get_ident
from collections.abc import Mapping
from typing import Any

from t2r_core import checks
from t2r_core.errors import RewardCodeError, closest

__all__ = ["RewardFunction", "compile_reward", "guarded", "format_reward_traceback", "classify_reward_exception"]

FILENAME = "<reward>"


class _Forbidden(BaseException):
    """Raised by the audit hook inside reward code; a BaseException so `except Exception` cannot swallow it."""

    def __init__(self, message: str, event: str) -> None:
        super().__init__(message)
        self.message = message
        self.event = event


class _Timeout(BaseException):
    """Raised by the SIGALRM handler while a timed reward call runs."""


# ----------------------------------------------------------------------------- the guard
def _library_roots() -> tuple[str, ...]:
    roots = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix) if p}
    for p in sys.path:
        if p and ("site-packages" in p or "dist-packages" in p or p.startswith(tuple(roots))):
            roots.add(os.path.realpath(p))
    return tuple(sorted(r.rstrip("/") + "/" for r in roots))


_CODE_SUFFIXES = (".py", ".pyc", ".so", ".pyi", ".pth")
_REFUSED_PREFIXES = (
    "os.",
    "subprocess.",
    "socket.",
    "ctypes.",
    "_ctypes",
    "shutil.",
    "pty.",
    "fcntl.",
    "mmap.",
    "sqlite3.",
    "urllib.",
    "http.",
    "ftplib.",
    "smtplib.",
    "imaplib.",
    "poplib.",
    "nntplib.",
    "telnetlib.",
    "webbrowser.",
    "winreg.",
    "_winapi.",
    "msvcrt.",
    "resource.",
    "signal.",
    "syslog.",
    "pickle.",
    "tempfile.",
    "glob.",
    "gc.",
    "sys.settrace",
    "sys.setprofile",
    "sys._getframe",
    "sys._current_frames",
    "sys._current_exceptions",
    "sys.addaudithook",
    "sys.unraisablehook",
    "sys.excepthook",
    "cpython.",
    "code.__new__",
    "function.__new__",
    "object.__getattr__",
    "builtins.input",
    "builtins.breakpoint",
)
_READ_OK_EVENTS = ("os.listdir", "os.scandir")  # import machinery, inside the library only


def _make_guard() -> tuple[Any, Any, Any, Any]:
    """Create the audit hook and its closures: (hook, enter, leave, take_violation)."""
    active: set[int] = set()  # thread ids whose code is guarded
    batched_threads: set[int] = set()
    violations: dict[int, _Forbidden] = {}
    roots_cache: list[tuple[str, ...]] = []
    get_ident = _get_ident
    refused = _REFUSED_PREFIXES

    def _lib_path(path: Any) -> bool:
        if isinstance(path, bytes):
            path = os.fsdecode(path)
        if not isinstance(path, str):
            return False
        if not roots_cache:
            roots_cache.append(_library_roots())
        real = os.path.realpath(path)
        return real.startswith(roots_cache[0])

    def refuse(tid: int, event: str, message: str) -> None:
        exc = _Forbidden(message, event)
        violations.setdefault(tid, exc)
        raise exc

    def hook(event: str, args: tuple[Any, ...]) -> None:
        if not active:
            return
        tid = get_ident()
        if tid not in active:
            return
        if event == "open":
            path, mode, flags = (tuple(args) + (None, None, None))[:3]
            writes = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
                isinstance(flags, int) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC)
            )
            if not writes and _lib_path(path) and str(path).endswith(_CODE_SUFFIXES):
                return  # lazy imports and warnings read library sources
            what = "write" if writes else "read"
            refuse(tid, event, f"reward code tried to {what} the file {path!r}; reward code has no file access")
        elif event == "import":
            module = str(args[0]) if args else ""
            if not checks.module_allowed(module, batched=tid in batched_threads, parents_ok=True):
                refuse(tid, event, f"reward code tried to import {module!r}, which is outside the allowed imports")
        elif event.startswith(refused):
            if event in _READ_OK_EVENTS and args and _lib_path(args[0]):
                return
            detail = ""
            if event.startswith("socket."):
                detail = " (network access)"
            elif event.startswith(("subprocess.", "os.system", "os.exec", "os.spawn", "os.posix_spawn", "os.fork")):
                detail = " (process creation)"
            elif event.startswith(("ctypes.", "_ctypes")):
                detail = " (native code)"
            elif event == "object.__getattr__":
                detail = f" (introspection of {args[1]!r})" if len(args) > 1 else " (introspection)"
            refuse(tid, event, f"reward code tried {event}{detail}, which the sandbox refuses")

    def enter(tid: int, batched: bool) -> None:
        active.add(tid)
        if batched:
            batched_threads.add(tid)

    def leave(tid: int) -> None:
        active.discard(tid)
        batched_threads.discard(tid)

    def take_violation(tid: int) -> _Forbidden | None:
        return violations.pop(tid, None)

    return hook, enter, leave, take_violation, active, batched_threads, violations


# the containers are held here only for the hot path of RewardFunction.__call__: reward code never sees
# this module (no imports of it, no dunder access to reach function globals)
_hook, _enter, _leave, _take_violation, _active, _batched_threads, _violations = _make_guard()
_hook_lock = threading.Lock()
_hook_installed = False


def _install_hook() -> None:
    global _hook_installed
    if _hook_installed:
        return
    with _hook_lock:
        if not _hook_installed:
            sys.addaudithook(_hook)
            _hook_installed = True


class guarded:
    """Context manager: run a block under the reward-code guard (used by the sandbox and tests)."""

    def __init__(self, batched: bool = False) -> None:
        self.batched = batched

    def __enter__(self) -> guarded:
        _install_hook()
        _enter(_get_ident(), self.batched)
        return self

    def __exit__(self, *exc: Any) -> None:
        _leave(_get_ident())
        _take_violation(_get_ident())


# ----------------------------------------------------------------------------- timer
# A timed call stores its deadline; a daemon watchdog thread checks it every _TICK seconds and, once it has
# passed, raises _Timeout in the main thread through the SIGALRM handler (``_thread.interrupt_main``; no OS
# signal is sent, so no system call is interrupted). Compared with arming ``signal.setitimer`` around each
# call this costs one clock read instead of two system calls (measured: ~0.2 us vs ~4.6 us per call),
# which matters because the reward runs at every env step. Off the main thread calls are not timed.
_MAIN_IDENT = threading.main_thread().ident
_INF = float("inf")
_TICK = 0.02
_deadline = [_INF]
_timer_state: dict[str, Any] = {"prev": None, "installed": False, "thread": None}
_monotonic = time.monotonic


def _on_alarm(signum: int, frame: Any) -> None:
    if _monotonic() >= _deadline[0]:
        raise _Timeout()
    prev = _timer_state["prev"]
    if callable(prev):
        prev(signum, frame)


def _watchdog() -> None:
    while True:
        time.sleep(_TICK)
        if _monotonic() >= _deadline[0]:
            try:
                _thread.interrupt_main(signal.SIGALRM)
            except Exception:  # pragma: no cover - interpreter shutting down
                return


def _install_timer() -> bool:
    """Install the SIGALRM handler and start the watchdog (main thread only); True when timing works."""
    if _timer_state["installed"] and _timer_state["thread"] is not None:
        return True
    if _get_ident() != _MAIN_IDENT or not hasattr(signal, "SIGALRM"):
        return False
    if not _timer_state["installed"]:
        _timer_state["prev"] = signal.signal(signal.SIGALRM, _on_alarm)
        _timer_state["installed"] = True
    if _timer_state["thread"] is None:
        t = threading.Thread(target=_watchdog, name="t2r-reward-watchdog", daemon=True)
        t.start()
        _timer_state["thread"] = t
    return True


def _after_fork() -> None:
    _timer_state["thread"] = None  # threads do not survive a fork
    _deadline[0] = _INF


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def start_timer() -> bool:
    """Start the call timer now (the sandbox does so before it forbids new threads)."""
    return _install_timer()


# ----------------------------------------------------------------------------- builtins
def _safe_attr_name(name: Any) -> str:
    if not isinstance(name, str):
        raise TypeError("attribute name must be a string")
    if name.startswith("__") or name in checks.FORBIDDEN_ATTRS:
        raise _Forbidden(f"attribute {name!r} is not allowed in reward code", "getattr")
    return name


def _getattr(obj: Any, name: str, *default: Any) -> Any:
    return getattr(obj, _safe_attr_name(name), *default)


def _hasattr(obj: Any, name: str) -> bool:
    return hasattr(obj, _safe_attr_name(name))


def _setattr(obj: Any, name: str, value: Any) -> None:
    setattr(obj, _safe_attr_name(name), value)


def _delattr(obj: Any, name: str) -> None:
    delattr(obj, _safe_attr_name(name))


def _print(*args: Any, **kwargs: Any) -> None:
    """Reward code's ``print`` is a no-op: it runs every env step (and stdout is the sandbox's pipe)."""


_SAFE_BUILTIN_NAMES = """abs all any ascii bin bool bytes callable chr classmethod complex dict divmod enumerate
filter float format frozenset hash hex id int isinstance issubclass iter len list map max min next oct ord pow
property range repr reversed round set slice sorted staticmethod str sum super tuple zip
Exception ArithmeticError AssertionError AttributeError IndexError KeyError LookupError NameError
NotImplementedError OverflowError RuntimeError StopIteration TypeError ValueError ZeroDivisionError
FloatingPointError ImportError UserWarning Warning RuntimeWarning DeprecationWarning
NotImplemented Ellipsis False True None""".split()

_real_import = _builtins.__import__


def _make_import(batched: bool) -> Any:
    def guarded_import(name: str, globals: Any = None, locals: Any = None, fromlist: Any = (), level: int = 0) -> Any:
        if level:
            raise _Forbidden("relative imports are not allowed in reward code", "import")
        verdict = checks.import_verdict(name, list(fromlist or ()), batched=batched)
        if verdict is not None:
            if verdict[0] == "forbidden":
                raise _Forbidden(verdict[1], "import")
            raise ImportError(verdict[1], name=name)
        tid = _get_ident()
        _leave(tid)  # the allowed package is trusted code: import it unguarded
        try:
            return _real_import(name, globals, locals, fromlist, level)
        finally:
            _enter(tid, batched)

    return guarded_import


def _safe_builtins(batched: bool) -> dict[str, Any]:
    # a copy of the real builtins dict with everything else deleted: measured faster for LOAD_GLOBAL than a
    # dict built from scratch (~0.07 us per builtin lookup in CPython 3.11)
    keep = set(_SAFE_BUILTIN_NAMES)
    b = dict(vars(_builtins))
    for name in list(b):
        if name not in keep:
            del b[name]
    b.update(
        getattr=_getattr,
        hasattr=_hasattr,
        setattr=_setattr,
        delattr=_delattr,
        print=_print,
        __import__=_make_import(batched),
    )
    return b


# ----------------------------------------------------------------------------- errors
def format_reward_traceback(exc: BaseException, code: str, *, limit: int = 6) -> str:
    """The traceback trimmed to the reward code's frames (plus the library frame that raised)."""
    import traceback

    lines = code.splitlines()
    frames = traceback.extract_tb(exc.__traceback__)
    out: list[str] = []
    reward_idx = [i for i, f in enumerate(frames) if f.filename == FILENAME]
    keep = frames[reward_idx[0] :] if reward_idx else frames[-1:]
    keep = [f for f in keep if os.path.basename(f.filename) != "rewardfn.py"]  # the guard's own frames
    if len(keep) > limit:
        keep = keep[:2] + keep[-(limit - 2) :]
    for f in keep:
        if f.filename == FILENAME:
            src = lines[f.lineno - 1].strip() if f.lineno and 0 < f.lineno <= len(lines) else ""
            out.append(f"  reward code, line {f.lineno}, in {f.name}\n    {src}")
        else:
            out.append(f"  {os.path.basename(f.filename)}, line {f.lineno}, in {f.name}")
    if isinstance(exc, _Forbidden):
        exc_line = f"refused by the sandbox: {exc.message}"
    elif isinstance(exc, _Timeout):
        exc_line = "stopped: the call exceeded its time limit"
    else:
        exc_line = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    return "Traceback (most recent call last):\n" + "\n".join(out) + "\n" + exc_line


_SHAPE_WORDS = (
    "broadcast",
    "shape",
    "dimension",
    "aligned",
    "size of tensor",
    "out of bounds",
    "too many indices",
    "reshape",
    "matmul",
    "must match",
    "only integer scalar arrays",
    "only size-1 arrays",
    "truth value of an array",
    "mismatch",
    "unhashable type: 'numpy.ndarray'",
    "not subscriptable",
    "invalid index",
)


def _error_line(exc: BaseException) -> int | None:
    import traceback

    line = None
    for f in traceback.extract_tb(exc.__traceback__):
        if f.filename == FILENAME:
            line = f.lineno
    return line


def _parse_abstraction(abstraction: Any) -> Any:
    if abstraction is None:
        return None
    if hasattr(abstraction, "classes") and hasattr(abstraction, "root"):
        return abstraction
    from t2r_core.abstraction import parse_description

    try:
        return parse_description(str(abstraction))
    except Exception:
        return None


def _classify_attribute_error(exc: AttributeError, code: str, abst: Any, line: int | None) -> RewardCodeError | None:
    import ast

    name = getattr(exc, "name", None)
    obj = getattr(exc, "obj", None)
    if name is None:
        return None
    import types

    if isinstance(obj, types.ModuleType):
        cands = [n for n in dir(obj) if not n.startswith("_")]
        near = closest(name, cands)
        msg = f"module {obj.__name__!r} has no attribute {name!r}"
        if near:
            msg += f"; did you mean {', '.join(near)}?"
        return RewardCodeError("wrong_package", msg, name=name, module=obj.__name__, closest=near, line=line)
    if abst is None:
        return None
    # find the self-chain on the failing line that ends in `name`
    if line is not None:
        try:
            tree = ast.parse(code, filename=FILENAME)
        except SyntaxError:
            tree = None
        if tree is not None:
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and node.attr == name and getattr(node, "lineno", None) == line:
                    chain = checks._self_chain(node)
                    if not chain:
                        continue
                    owner, i = checks.resolve_chain(abst, chain)
                    if owner is not None:
                        expr = "self" + "".join(f".{p}" if isinstance(p, str) else "[...]" for p in chain[: i + 1])
                        et, msg, details = checks.describe_member_error(abst, owner, str(chain[i]), expr)
                        return RewardCodeError(et, f"line {line}: {msg}", line=line, **details)
                    # the chain resolves up to a non-class value (float, array)
                    prefix = chain[:-1]
                    path = "self" + "".join(f".{p}" if isinstance(p, str) else "[...]" for p in prefix)
                    return RewardCodeError(
                        "attribute_hallucination",
                        f"line {line}: `{path}` is a {type(obj).__name__}; it has no attribute {name!r} "
                        "(see the types in the environment abstraction)",
                        name=name,
                        line=line,
                    )
    others = abst.classes_with(name)
    if others:
        return RewardCodeError(
            "class_attribute_misuse",
            f"line {line}: {type(obj).__name__} has no attribute {name!r}; in the abstraction it belongs to "
            f"{', '.join(others)}",
            name=name,
            classes=others,
            line=line,
        )
    near = closest(name, sorted(abst.all_members()))
    msg = f"line {line}: {type(obj).__name__} has no attribute {name!r}, and no class of the abstraction has it"
    if near:
        msg += f"; closest valid names: {', '.join(near)}"
    return RewardCodeError("attribute_hallucination", msg, name=name, closest=near, line=line)


def classify_reward_exception(exc: BaseException, code: str, abstraction: Any = None) -> RewardCodeError:
    """Turn what reward code raised into a classified :class:`RewardCodeError` with a trimmed traceback."""
    if isinstance(exc, RewardCodeError):
        return exc
    tb = format_reward_traceback(exc, code)
    line = _error_line(exc)
    where = f"line {line}: " if line else ""
    if isinstance(exc, _Forbidden):
        return RewardCodeError("forbidden", f"{where}{exc.message}", event=exc.event, line=line, traceback=tb)
    if isinstance(exc, _Timeout):
        return RewardCodeError("timeout", f"{where}the reward call exceeded its time limit", line=line, traceback=tb)
    if isinstance(exc, MemoryError):
        return RewardCodeError(
            "forbidden", f"{where}the reward code ran out of memory (exceeded the sandbox memory limit)", traceback=tb
        )
    if isinstance(exc, RecursionError):
        return RewardCodeError("runtime_error", f"{where}infinite recursion: {exc}", line=line, traceback=tb)
    if isinstance(exc, AttributeError):
        err = _classify_attribute_error(exc, code, _parse_abstraction(abstraction), line)
        if err is not None:
            err.details["traceback"] = tb
            return err
        return RewardCodeError("attribute_hallucination", f"{where}{exc}", line=line, traceback=tb)
    if isinstance(exc, ImportError):
        return RewardCodeError("wrong_package", f"{where}{exc}", line=line, traceback=tb)
    if isinstance(exc, NameError):
        return RewardCodeError(
            "runtime_error",
            f"{where}{exc} (reward code has no file/exec/introspection builtins; import what you use)",
            line=line,
            traceback=tb,
        )
    text = str(exc)
    low = text.lower()
    if isinstance(exc, ValueError | IndexError | TypeError | RuntimeError) and any(w in low for w in _SHAPE_WORDS):
        return RewardCodeError("syntax_or_shape", f"{where}{type(exc).__name__}: {text}", line=line, traceback=tb)
    return RewardCodeError("runtime_error", f"{where}{type(exc).__name__}: {text}", line=line, traceback=tb)


# ----------------------------------------------------------------------------- the callable
def _to_float(value: Any) -> float:
    """A real scalar as float, or raise 'syntax_or_shape'."""
    if isinstance(value, bool | int | float):
        return float(value)
    shape = getattr(value, "shape", None)
    if shape is not None:
        size = 1
        for d in shape:
            size *= int(d)
        if size != 1:
            raise RewardCodeError(
                "syntax_or_shape",
                f"compute_dense_reward returned an array of shape {tuple(shape)}; it must return one float "
                "(reduce it, e.g. with np.sum or np.linalg.norm)",
                shape=list(shape),
            )
        dtype = getattr(value, "dtype", None)
        if dtype is not None and "complex" in str(dtype):
            raise RewardCodeError("syntax_or_shape", "compute_dense_reward returned a complex number; it must be real")
        try:
            return float(value.reshape(()) if hasattr(value, "reshape") else value)
        except (TypeError, ValueError) as exc:
            raise RewardCodeError(
                "syntax_or_shape", f"compute_dense_reward returned {type(value).__name__}: {exc}"
            ) from None
    if isinstance(value, complex):
        raise RewardCodeError("syntax_or_shape", "compute_dense_reward returned a complex number; it must be real")
    if value is None:
        raise RewardCodeError(
            "syntax_or_shape", "compute_dense_reward returned None; end it with `return reward` (a float)"
        )
    try:
        return float(value)
    except (TypeError, ValueError):
        raise RewardCodeError(
            "syntax_or_shape",
            f"compute_dense_reward returned {type(value).__name__}; it must return a float (or (float, dict))",
        ) from None


def _to_vector(value: Any) -> Any:
    """A batched reward: a 1-D tensor/array of per-env rewards."""
    shape = getattr(value, "shape", None)
    if shape is None or len(shape) == 0:
        raise RewardCodeError(
            "syntax_or_shape",
            f"a batched reward must return a tensor of per-env rewards (shape (num_envs,)), got a scalar "
            f"{type(value).__name__}; do not reduce over the envs",
        )
    if len(shape) == 2 and shape[-1] == 1:
        value = value.reshape(-1)
        shape = value.shape
    if len(shape) > 1:
        raise RewardCodeError(
            "syntax_or_shape",
            f"a batched reward must return one reward per env (shape (num_envs,)), got shape {tuple(shape)}",
            shape=list(shape),
        )
    return value


def _all_finite(value: Any) -> bool:
    if isinstance(value, float):
        return value - value == 0.0
    mod = type(value).__module__
    if mod.startswith("torch"):
        import torch

        return bool(torch.isfinite(value).all())
    import numpy as np

    return bool(np.isfinite(np.asarray(value, dtype=float)).all())


# ----------------------------------------------------------------------------- term capture (opt-in)
# Names reward code cannot write (the static checks refuse dunder names): the rewrite is invisible to it.
_CAPTURE_FN = "__t2r_capture__"
_LOCALS_FN = "__t2r_locals__"
_WEIGHTS_NAME = "__t2r_weights__"
_SKIP_LOCALS = frozenset({"self", "action"})


def _capture(value: Any, local_vars: dict[str, Any], skip: frozenset[str] = frozenset()) -> Any:
    """``return value`` of captured reward code: ``(value, {scalar locals})`` unless it returns terms itself.

    ``skip``: locals the code only ever assigns a literal (weights such as ``w_dist = 0.5``): not terms.
    """
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], Mapping):
        return value
    terms: dict[str, float] = {}
    for k, v in local_vars.items():
        if k in _SKIP_LOCALS or k in skip or k.startswith("_") or isinstance(v, bool):
            continue
        if isinstance(v, int | float):
            terms[k] = float(v)
        elif getattr(v, "shape", None) == () or getattr(v, "size", 0) == 1 and hasattr(v, "dtype"):
            try:
                f = float(v)
            except (TypeError, ValueError):
                continue
            terms[k] = f
    terms = {k: t for k, t in terms.items() if t - t == 0.0}  # finite only
    return value, terms


def _rewrite_returns(tree: Any) -> None:
    """``return X`` -> ``return __t2r_capture__(X, __t2r_locals__())`` in ``compute_dense_reward`` (not in nested defs)."""
    import ast

    fn = next((n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == checks.REWARD_FN), None)
    if fn is None:
        return

    def literal(node: Any) -> bool:
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            node = node.operand
        return isinstance(node, ast.Constant) and isinstance(node.value, int | float)

    # names whose every assignment is a numeric literal are weights, not terms
    assigned: dict[str, bool] = {}
    loop_vars: set[str] = set()  # loop indices are not terms either
    for node in ast.walk(fn):
        if isinstance(node, ast.For):
            loop_vars.update(t.id for t in ast.walk(node.target) if isinstance(t, ast.Name))
        if isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    assigned[t.id] = assigned.get(t.id, True) and literal(node.value)
        elif isinstance(node, ast.AnnAssign | ast.AugAssign) and isinstance(node.target, ast.Name):
            ok = isinstance(node, ast.AnnAssign) and node.value is not None and literal(node.value)
            assigned[node.target.id] = assigned.get(node.target.id, True) and ok
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            assigned.setdefault(node.id, False)  # for targets, with targets, walrus, tuple unpacking
    weights = tuple(sorted({k for k, v in assigned.items() if v} | loop_vars))
    skip = ast.Call(func=ast.Name("frozenset", ast.Load()), args=[ast.Constant(weights)], keywords=[])

    class _Returns(ast.NodeTransformer):
        def visit_FunctionDef(self, node: Any) -> Any:  # nested functions keep their returns
            return node if node is not fn else self.generic_visit(node)

        visit_AsyncFunctionDef = visit_FunctionDef

        def visit_Lambda(self, node: Any) -> Any:
            return node

        def visit_ClassDef(self, node: Any) -> Any:
            return node

        def visit_Return(self, node: Any) -> Any:
            value = node.value if node.value is not None else ast.Constant(None)
            call = ast.Call(
                func=ast.Name(_CAPTURE_FN, ast.Load()),
                args=[value, ast.Call(func=ast.Name(_LOCALS_FN, ast.Load()), args=[], keywords=[]),
                      ast.Name(_WEIGHTS_NAME, ast.Load())],
                keywords=[],
            )
            return ast.copy_location(ast.Return(value=call), node)

    _Returns().visit(fn)
    # the weights' names, bound once at module level (a dunder name: reward code cannot reach it)
    tree.body.append(ast.Assign(targets=[ast.Name(_WEIGHTS_NAME, ast.Store())], value=skip))
    ast.fix_missing_locations(tree)


def _rebuild(code: str, batched: bool, call_timeout: float | None, abstraction: Any,
             capture_terms: bool = False) -> RewardFunction:
    return compile_reward(code, batched=batched, call_timeout=call_timeout, abstraction=abstraction,
                          capture_terms=capture_terms)


class RewardFunction:
    """``reward(view, action) -> float`` (a per-env vector for batched code).

    ``last_terms`` holds the named terms of the last call when the code returns
    ``(reward, {name: value})``, else ``None``. Picklable: it recompiles from
    its source in the receiving process.
    """

    __slots__ = (
        "code",
        "batched",
        "call_timeout",
        "abstraction",
        "last_terms",
        "_fn",
        "_namespace",
        "_abst",
        "__weakref__",
    )

    def __init__(
        self,
        code: str,
        fn: Any,
        namespace: dict[str, Any],
        *,
        batched: bool,
        call_timeout: float | None,
        abstraction: Any = None,
    ) -> None:
        self.code = code
        self.batched = batched
        self.call_timeout = call_timeout if call_timeout and call_timeout > 0 else None
        self.abstraction = abstraction
        self._abst = _parse_abstraction(abstraction)
        self.last_terms: dict[str, float] | None = None
        self._fn = fn
        self._namespace = namespace

    def __reduce__(self) -> Any:
        abst = self.abstraction if isinstance(self.abstraction, str | type(None)) else None
        return (_rebuild, (self.code, self.batched, self.call_timeout, abst, _CAPTURE_FN in self._namespace))

    def __repr__(self) -> str:
        return f"<RewardFunction batched={self.batched} timeout={self.call_timeout}>"

    def __call__(self, view: Any, action: Any) -> Any:
        tid = _get_ident()
        timeout = self.call_timeout
        timed = timeout is not None and tid == _MAIN_IDENT and (_timer_state["thread"] is not None or _install_timer())
        _active.add(tid)
        if self.batched:
            _batched_threads.add(tid)
        if timed:
            _deadline[0] = _monotonic() + timeout
        converted = False
        try:
            value = self._fn(view, action)
            if not isinstance(value, float):
                # anything but a float is converted while still guarded: its methods are not trusted
                value = self._convert(value)
                converted = True
        except BaseException as exc:
            if timed:
                _deadline[0] = _INF
            _leave(tid)
            v = _take_violation(tid)
            if isinstance(exc, _Timeout):
                raise RewardCodeError(
                    "timeout",
                    f"a call of compute_dense_reward exceeded its {timeout:g} s time limit (infinite loop or "
                    "heavy computation?)",
                    traceback=format_reward_traceback(exc, self.code),
                    limit_s=timeout,
                ) from None
            if isinstance(exc, KeyboardInterrupt):
                raise
            raise classify_reward_exception(v if v is not None else exc, self.code, self._abst) from None
        if timed:
            _deadline[0] = _INF
        _active.discard(tid)
        if self.batched:
            _batched_threads.discard(tid)
        if _violations:
            v = _take_violation(tid)
            if v is not None:  # the code caught the refusal and carried on: still a violation
                raise RewardCodeError("forbidden", v.message, event=v.event)
        if converted:
            return value
        # the fast path: a float (or np.float64)
        self.last_terms = None
        if value - value == 0.0:
            return float(value)
        raise RewardCodeError(
            "non_finite",
            f"compute_dense_reward returned a non-finite value ({value}); guard divisions and logs "
            "(e.g. np.clip, + 1e-8)",
        )

    def _convert(self, value: Any) -> Any:
        """A non-float return value as float (vector when batched); sets ``last_terms``."""
        terms = None
        if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], Mapping):
            value, raw_terms = value
            try:
                terms = {str(k): float(t) for k, t in raw_terms.items()}
            except (TypeError, ValueError) as exc:
                raise RewardCodeError("syntax_or_shape", f"the terms dict must map names to floats: {exc}") from None
        out = _to_vector(value) if self.batched else _to_float(value)
        if not _all_finite(out):
            raise RewardCodeError(
                "non_finite",
                f"compute_dense_reward returned a non-finite value ({out}); guard divisions and logs "
                "(e.g. np.clip, + 1e-8)",
                terms=terms,
            )
        self.last_terms = terms
        return out


def compile_reward(
    code: str,
    *,
    batched: bool = False,
    call_timeout: float | None = 1.0,
    abstraction: Any = None,
    capture_terms: bool = False,
) -> RewardFunction:
    """Check and compile reward source into a :class:`RewardFunction`.

    ``abstraction`` (description text or a parsed ``Abstraction``) makes the
    static check resolve ``self.`` chains and the run-time classification of
    attribute errors name the valid attributes. Raises
    :class:`~t2r_core.errors.RewardCodeError`.

    ``capture_terms=True`` (for statistics, not for training's hot path): after
    the static checks, every ``return`` of ``compute_dense_reward`` is rewritten
    to also hand back the function's scalar-valued local variables, so that
    ``last_terms`` holds named terms for plain-float rewards too (a returned
    ``(float, dict)`` keeps its own dict). The reward code cannot see the change.
    """
    checked = checks.check_code(code, batched=batched)
    abst = _parse_abstraction(abstraction)
    if abst is not None:
        checks.check_attributes(checked, abst)
    if capture_terms and not batched:
        _rewrite_returns(checked.tree)
    # import the allowed modules the code names now, unguarded, so that the guarded run finds them loaded
    for mod in checked.imports:
        try:
            _real_import(mod)
        except ImportError as exc:
            raise RewardCodeError("wrong_package", f"cannot import {mod!r}: {exc}", module=mod) from None
    try:
        compiled = compile(checked.tree, FILENAME, "exec")
    except (SyntaxError, ValueError) as exc:
        raise RewardCodeError("syntax_or_shape", f"the code does not compile: {exc}") from None
    namespace: dict[str, Any] = {"__builtins__": _safe_builtins(batched), "__name__": "t2r_reward"}
    if capture_terms and not batched:
        namespace[_CAPTURE_FN] = _capture
        namespace[_LOCALS_FN] = locals  # the builtin: called from the reward's frame, it reads that frame
    _install_hook()
    tid = _get_ident()
    timed = call_timeout is not None and call_timeout > 0 and tid == _MAIN_IDENT and _install_timer()
    _enter(tid, batched)
    try:
        if timed:
            _deadline[0] = _monotonic() + max(call_timeout, 1.0) * 2
        try:
            exec(compiled, namespace)
        finally:
            if timed:
                _deadline[0] = _INF
            _leave(tid)
    except KeyboardInterrupt:
        raise
    except _Timeout:
        _take_violation(tid)
        raise RewardCodeError("timeout", "the module body of the reward code did not finish in time") from None
    except BaseException as exc:
        v = _take_violation(tid)
        err = classify_reward_exception(v if v is not None else exc, code, abst)
        raise RewardCodeError(
            err.error_type,
            "while loading the module: " + err.reason,
            **{k: v for k, v in err.details.items() if k != "error_type"},
        ) from None
    v = _take_violation(tid)
    if v is not None:
        raise RewardCodeError("forbidden", v.message, event=v.event)
    fn = namespace.get(checks.REWARD_FN)
    if not callable(fn):
        raise RewardCodeError("bad_signature", f"{checks.REWARD_FN} is not a function after loading the module")
    return RewardFunction(code, fn, namespace, batched=batched, call_timeout=call_timeout, abstraction=abstraction)
