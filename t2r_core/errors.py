"""Errors with a class, a message a person can act on, and a CLI exit code."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any

__all__ = [
    "T2RError",
    "ConfigError",
    "UnknownNameError",
    "DuplicateNameError",
    "RewardCodeError",
    "LLMError",
    "RunError",
    "closest",
]


def closest(name: str, candidates: Iterable[str], n: int = 3) -> list[str]:
    """The names in ``candidates`` closest to ``name`` (for "did you mean")."""
    cands = sorted(set(candidates))
    found = difflib.get_close_matches(name, cands, n=n, cutoff=0.5)
    if not found:
        # substring matches help with partial names ("hopper" -> mujoco/hopper-...)
        found = [c for c in cands if name and name.lower() in c.lower()][:n]
    return found


class T2RError(Exception):
    """Base class. ``exit_code`` is what the CLI exits with."""

    exit_code = 1
    kind = "error"

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.message = message
        self.details = details

    def to_dict(self) -> dict[str, Any]:
        return {"error": self.kind, "message": self.message, **{k: v for k, v in self.details.items() if _jsonable(v)}}


def _jsonable(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool, list, dict, type(None)))


class ConfigError(T2RError):
    """Invalid configuration: names the key and what is allowed."""

    exit_code = 2
    kind = "config"


class UnknownNameError(T2RError):
    """A task, family, backend, retriever or trainer name nobody registered."""

    exit_code = 2
    kind = "unknown_name"

    def __init__(self, what: str, name: str, known: Iterable[str]) -> None:
        known = list(known)
        matches = closest(name, known)
        msg = f"unknown {what} {name!r}"
        if matches:
            msg += f"; did you mean {', '.join(repr(m) for m in matches)}?"
        elif known:
            shown = sorted(known)[:12]
            msg += f"; known: {', '.join(shown)}{' ...' if len(known) > 12 else ''}"
        else:
            msg += f"; no {what} is registered (is the plugin installed? see `t2r plugins list`)"
        super().__init__(msg, what=what, name=name, suggestions=matches)


class DuplicateNameError(T2RError):
    """Two plugins registered the same name."""

    exit_code = 2
    kind = "duplicate_name"


class RewardCodeError(T2RError):
    """Reward code that failed validation or raised at run time.

    ``error_type`` is one of :data:`t2r_core.protocols.ERROR_TYPES`.
    """

    kind = "reward_code"

    def __init__(self, error_type: str, message: str, **details: Any) -> None:
        super().__init__(f"[{error_type}] {message}", error_type=error_type, **details)
        self.error_type = error_type
        self.reason = message


class LLMError(T2RError):
    """A provider failed: says which model, which base URL, which env var."""

    kind = "llm"

    def __init__(self, message: str, *, retryable: bool = False, **details: Any) -> None:
        super().__init__(message, retryable=retryable, **details)
        self.retryable = retryable


class RunError(T2RError):
    """A run could not proceed (missing run, bad state, interrupted stage)."""

    kind = "run"
