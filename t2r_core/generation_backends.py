"""The built-in offline LLM backends: ``library`` (the default) and ``replay``.

- ``library`` asks no language model: it returns the best-matching verified
  reward of the pool for the instruction (the task's own expert entry is
  allowed) and says so plainly in its reply and in ``last_note``. Each repair
  round returns the next-best entry.
- ``replay`` plays back a recorded session file (``llm.replay``): JSON (a list,
  or ``{"entries": [...]}``) or JSONL of entries ``{"prompt": str | "messages":
  [...], "reply": str | "replies": [str, ...]}``. An entry's ``prompt`` must equal
  the last user message and ``messages`` the whole conversation, unless
  ``llm.replay_lenient``; an entry with neither matches any request. The
  ``transcript.jsonl`` that ``t2r generate --out`` writes is such a file.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from t2r_core.errors import LLMError

__all__ = ["LibraryBackend", "ReplayBackend", "load_session"]


def _last_user(messages: list[dict[str, str]]) -> str:
    for m in reversed(messages):
        if m.get("role") == "user":
            return m.get("content", "")
    return ""


def _norm(text: str) -> str:
    return "\n".join(line.rstrip() for line in str(text).replace("\r\n", "\n").strip().splitlines())


class LibraryBackend:
    """Reuses verified rewards from the pool instead of generating one (offline default)."""

    name = "library"

    def __init__(self, config: Any = None) -> None:
        self.llm_config = config
        self.config: Any = None
        self.retriever: Any = None
        self.last_note = ""
        self.last_model = "library"
        self.last_entry: Any = None
        self._served: dict[str, set[str]] = {}

    def bind(self, *, config: Any = None, retriever: Any = None) -> None:
        """Give the backend the full config and/or the retriever to read from."""
        if config is not None:
            self.config = config
        if retriever is not None:
            self.retriever = retriever

    def _get_retriever(self) -> Any:
        if self.retriever is None:
            from t2r_core.config import load_config
            from t2r_core.generation import make_retriever

            self.retriever = make_retriever(self.config or load_config())
        return self.retriever

    def complete(
        self,
        messages: list[dict[str, str]],
        *,
        n: int = 1,
        temperature: float = 0.7,
        max_tokens: int | None = None,
        context: Mapping[str, Any] | None = None,
    ) -> list[str]:
        ctx = dict(context or {})
        instruction = ctx.get("instruction") or _last_user(messages)
        family = ctx.get("family")
        task_id = ctx.get("task_id") or ""
        if ctx.get("stage", "generate") == "generate":
            self._served[task_id] = set()
        served = self._served.setdefault(task_id, set())
        hits = self._get_retriever().query(instruction, max(8, len(served) + n), family=family)
        fresh = [h for h in hits if h.example.key not in served]
        if not fresh:
            where = f"family {family!r}" if family else "the pool"
            raise LLMError(
                f"the library backend has no (further) verified reward for {where}; configure a language model "
                "(e.g. `--llm gpt-4` or `--llm ollama/codellama`) to generate one",
                backend="library",
            )
        replies = []
        for h in fresh[:n]:
            ex = h.example
            served.add(ex.key)
            self.last_entry = ex
            replies.append(
                "No language model was asked: the `library` backend reused a verified reward from the pool "
                f"instead of generating one. It is the reward of task {ex.task_id} (provenance: {ex.provenance}; "
                f"instruction: {ex.instruction!r}; similarity {h.score:.2f}).\n\n```python\n{ex.code.strip()}\n```\n"
            )
        ex = fresh[0].example
        self.last_note = (
            f"reused a library reward of {ex.task_id} (provenance {ex.provenance}, similarity {fresh[0].score:.2f}) "
            "instead of generating one"
        )
        return replies


def load_session(path: str | Path) -> list[dict[str, Any]]:
    """The entries of a replay session file (JSON or JSONL)."""
    p = Path(path)
    if not p.exists():
        raise LLMError(f"replay session file {p} does not exist (set llm.replay)", backend="replay")
    text = p.read_text()
    entries: Any
    try:
        entries = json.loads(text)
    except ValueError:
        entries = []
        for i, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                entries.append(json.loads(line))
            except ValueError as exc:
                raise LLMError(f"{p}:{i}: not JSON: {exc}", backend="replay") from None
    if isinstance(entries, dict):
        entries = entries.get("entries", [entries])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise LLMError(f"{p}: a replay session is a list of objects with 'reply' (or 'replies')", backend="replay")
    for i, e in enumerate(entries):
        if "reply" not in e and "replies" not in e:
            raise LLMError(f"{p}: entry {i} has no 'reply'", backend="replay")
    return entries


def _first_difference(expected: str, got: str) -> str:
    a, b = expected.splitlines(), got.splitlines()
    for i, (x, y) in enumerate(zip(a, b), 1):
        if x != y:
            return f"line {i}: recorded {x[:120]!r}, now {y[:120]!r}"
    return f"recorded {len(a)} lines, now {len(b)} lines"


class ReplayBackend:
    """Plays back a recorded session, in order."""

    name = "replay"

    def __init__(self, config: Any) -> None:
        path = getattr(config, "replay", None)
        if not path:
            raise LLMError(
                "the replay backend needs a session file: set llm.replay (T2R_LLM__REPLAY=path)", backend="replay"
            )
        self.path = Path(path)
        self.entries = load_session(self.path)
        self.lenient = bool(getattr(config, "replay_lenient", False))
        self.cursor = 0
        self.last_note = ""
        self.last_model = "replay"

    def complete(
        self,
        messages: list[dict[str, str]],
        *,
        n: int = 1,
        temperature: float = 0.7,
        max_tokens: int | None = None,
        context: Mapping[str, Any] | None = None,
    ) -> list[str]:
        if self.cursor >= len(self.entries):
            raise LLMError(
                f"replay session {self.path} is exhausted: it holds {len(self.entries)} replies and a "
                f"{len(self.entries) + 1}th was asked for",
                backend="replay",
            )
        entry = self.entries[self.cursor]
        if not self.lenient:
            self._check(entry, messages)
        self.cursor += 1
        replies = entry.get("replies") or [entry["reply"]]
        self.last_model = str(entry.get("model") or "replay")
        self.last_note = f"replayed reply {self.cursor} of {len(self.entries)} from {self.path.name}"
        return [str(r) for r in replies[: max(1, n)]]

    def _check(self, entry: dict[str, Any], messages: list[dict[str, str]]) -> None:
        where = f"replay session {self.path}, entry {self.cursor}"
        if "messages" in entry:
            rec = entry["messages"]
            if len(rec) != len(messages):
                raise LLMError(
                    f"{where}: the prompt does not match the recording ({len(rec)} recorded messages, "
                    f"{len(messages)} now); re-record it or set llm.replay_lenient = true",
                    backend="replay",
                )
            for i, (r, m) in enumerate(zip(rec, messages)):
                if r.get("role") != m.get("role") or _norm(r.get("content", "")) != _norm(m.get("content", "")):
                    diff = _first_difference(_norm(r.get("content", "")), _norm(m.get("content", "")))
                    raise LLMError(
                        f"{where}: message {i} ({m.get('role')}) does not match the recording ({diff}); "
                        "re-record it or set llm.replay_lenient = true",
                        backend="replay",
                    )
        elif "prompt" in entry:
            rec, now = _norm(entry["prompt"]), _norm(_last_user(messages))
            if rec != now:
                raise LLMError(
                    f"{where}: the prompt does not match the recording ({_first_difference(rec, now)}); "
                    "re-record it or set llm.replay_lenient = true",
                    backend="replay",
                )
