"""The run store: one directory per run, ``run.json`` its resumable record.

Layout (``runs/<id>/``)::

    run.json            config, task, and the state of every stage
    iter-1/             the first reward iteration
      prompt.md reply.md reward.py validation.json   (from generation)
      success.png       success rate vs steps over seeds
      seed-0/           one training seed
        curves.csv      steps, success_rate, mean_reward_return, mean_env_return
        tb/             TensorBoard scalars
        checkpoints/    model (and SAC replay buffer) at intervals
        policy.zip      the final policy
    iter-2/ ...         later (feedback) iterations; never overwritten
    rollout.mp4         the latest iteration's final policy
    report.html

``run.json`` is rewritten atomically (temp file + ``os.replace``) after every
change, so a ``kill -9`` leaves either the old or the new record, never a
torn one. Stage states are ``pending``, ``running``, ``done``, ``failed`` or
``skipped``. Iterations are a list: a feedback iteration appends
``iter-(N+1)`` and its stages; earlier iterations stay as they were.
"""

from __future__ import annotations

import json
import os
import secrets
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from t2r_core.errors import RunError

__all__ = ["Run", "RunStore", "STAGES", "new_run_id", "atomic_write_text", "atomic_write_json"]

STAGES = ("generate", "validate", "train", "evaluate", "report")
STATES = ("pending", "running", "done", "failed", "skipped")
RUN_JSON = "run.json"


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _file_mode()


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old or the new content, never a mix."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _FILE_MODE)  # mkstemp makes 0600 files; give them the usual mode
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")


def new_run_id(task_id: str) -> str:
    """``YYYYmmdd-HHMMSS-<task-name>-<4 hex>``: sortable, readable, unique."""
    name = task_id.split("/", 1)[-1].replace("/", "-")
    return f"{time.strftime('%Y%m%d-%H%M%S')}-{name}-{secrets.token_hex(2)}"


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


@dataclass
class Run:
    """One run directory and its record. Every mutation is saved at once."""

    path: Path
    data: dict[str, Any]

    # ----------------------------------------------------------------- basics
    @property
    def id(self) -> str:
        return self.data["id"]

    @property
    def task_id(self) -> str:
        return self.data["task"]

    @property
    def state(self) -> str:
        return self.data.get("state", "pending")

    def save(self) -> None:
        self.data["updated"] = _now()
        atomic_write_json(self.path / RUN_JSON, self.data)

    def reload(self) -> Run:
        self.data = json.loads((self.path / RUN_JSON).read_text())
        return self

    def set_state(self, state: str, *, error: dict[str, Any] | None = None) -> None:
        assert state in STATES or state == "interrupted", state
        self.data["state"] = state
        if error is not None:
            self.data["error"] = error
        elif state in ("running", "done"):
            self.data["error"] = None
        self.save()

    # ------------------------------------------------------------- iterations
    @property
    def iterations(self) -> list[dict[str, Any]]:
        return self.data.setdefault("iterations", [])

    def iteration(self, n: int | None = None) -> dict[str, Any]:
        """Iteration ``n`` (1-based); the latest when ``n`` is None."""
        its = self.iterations
        if not its:
            raise RunError(f"run {self.id} has no iteration yet")
        if n is None:
            return its[-1]
        for it in its:
            if it["n"] == n:
                return it
        raise RunError(f"run {self.id} has no iteration {n}")

    def add_iteration(self, *, reward_source: str, instruction: str, feedback: str | None = None) -> dict[str, Any]:
        """Append ``iter-(N+1)`` with every stage pending and return it."""
        n = (self.iterations[-1]["n"] + 1) if self.iterations else 1
        it = {
            "n": n,
            "dir": f"iter-{n}",
            "reward_source": reward_source,
            "instruction": instruction,
            "feedback": feedback,
            "stages": {s: {"state": "pending"} for s in STAGES},
            "seeds": {},
        }
        self.iterations.append(it)
        self.iter_dir(n).mkdir(parents=True, exist_ok=True)
        self.save()
        return it

    def iter_dir(self, n: int) -> Path:
        return self.path / f"iter-{n}"

    def seed_dir(self, n: int, seed: int) -> Path:
        return self.iter_dir(n) / f"seed-{seed}"

    # ----------------------------------------------------------------- stages
    def stage(self, n: int, name: str) -> dict[str, Any]:
        return self.iteration(n)["stages"][name]

    def set_stage(self, n: int, name: str, state: str, **fields: Any) -> dict[str, Any]:
        """Set a stage's state (and extra fields) and save."""
        if name not in STAGES:
            raise ValueError(f"unknown stage {name!r}")
        if state not in STATES:
            raise ValueError(f"unknown state {state!r}")
        st = self.stage(n, name)
        st["state"] = state
        st[{"running": "started", "done": "finished", "failed": "finished"}.get(state, "at")] = _now()
        if state != "failed":
            st.pop("error", None)
        st.update(fields)
        self.save()
        return st

    def seed_record(self, n: int, seed: int) -> dict[str, Any]:
        seeds = self.iteration(n).setdefault("seeds", {})
        return seeds.setdefault(str(seed), {"state": "pending", "steps": 0})

    def set_seed(self, n: int, seed: int, **fields: Any) -> dict[str, Any]:
        rec = self.seed_record(n, seed)
        rec.update(fields)
        self.save()
        return rec

    @contextmanager
    def stage_running(self, n: int, name: str, **fields: Any) -> Iterator[dict[str, Any]]:
        """Mark a stage running; done on exit, failed (with the error) on an exception."""
        st = self.set_stage(n, name, "running", **fields)
        try:
            yield st
        except BaseException as exc:
            self.set_stage(n, name, "failed", error=error_record(exc))
            raise
        else:
            self.set_stage(n, name, "done")

    def to_dict(self) -> dict[str, Any]:
        return dict(self.data)


def error_record(exc: BaseException) -> dict[str, Any]:
    """A JSON-able description of an exception for ``run.json``."""
    from t2r_core.errors import RewardCodeError, T2RError

    rec: dict[str, Any] = {"type": type(exc).__name__, "message": str(exc)}
    if isinstance(exc, RewardCodeError):
        rec["error_type"] = exc.error_type
        rec["message"] = exc.message
        tb = exc.details.get("traceback")
        if tb:
            rec["traceback"] = tb
    elif isinstance(exc, T2RError):
        rec["message"] = exc.message
    elif isinstance(exc, KeyboardInterrupt):
        rec["message"] = "interrupted"
    return rec


class RunStore:
    """The directory of runs (``config.runs_dir``)."""

    def __init__(self, root: str | os.PathLike[str] = "runs") -> None:
        self.root = Path(root)

    def create(self, *, task_id: str, config: dict[str, Any], kind: str, **fields: Any) -> Run:
        """A fresh run directory with its ``run.json``."""
        self.root.mkdir(parents=True, exist_ok=True)
        for _ in range(20):
            rid = new_run_id(task_id)
            path = self.root / rid
            try:
                path.mkdir()
                break
            except FileExistsError:
                continue
        else:  # pragma: no cover - 20 collisions of 16 bits within one second
            raise RunError("could not allocate a run id")
        data = {
            "id": rid,
            "kind": kind,  # "run" (generate..report) or "train" (a given reward)
            "task": task_id,
            "created": _now(),
            "state": "pending",
            "error": None,
            "config": config,
            **fields,
            "iterations": [],
        }
        run = Run(path, data)
        run.save()
        return run

    def open(self, ref: str | os.PathLike[str]) -> Run:
        """A run by id, by path, or ``latest``."""
        ref_s = str(ref)
        cands = [Path(ref_s), self.root / ref_s]
        if ref_s == "latest":
            runs = self.list()
            if not runs:
                raise RunError(f"no runs in {self.root}")
            return runs[-1]
        for p in cands:
            if (p / RUN_JSON).is_file():
                try:
                    return Run(p, json.loads((p / RUN_JSON).read_text()))
                except json.JSONDecodeError as exc:
                    raise RunError(f"{p / RUN_JSON} is not valid JSON: {exc}") from None
        known = [r.name for r in sorted(self.root.glob("*")) if (r / RUN_JSON).is_file()] if self.root.is_dir() else []
        from t2r_core.errors import closest

        hint = closest(ref_s, known)
        msg = f"no run {ref_s!r} (looked in {self.root})"
        if hint:
            msg += f"; did you mean {', '.join(hint)}?"
        raise RunError(msg)

    def list(self) -> list[Run]:
        """Every run, oldest first."""
        if not self.root.is_dir():
            return []
        out = []
        for p in sorted(self.root.iterdir()):
            f = p / RUN_JSON
            if f.is_file():
                try:
                    out.append(Run(p, json.loads(f.read_text())))
                except json.JSONDecodeError:
                    continue
        out.sort(key=lambda r: (r.data.get("created", ""), r.id))
        return out
