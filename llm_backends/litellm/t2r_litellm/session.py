"""Write a session file the core ``replay`` backend plays back (``llm.record`` / ``--record FILE``).

The format is the one :func:`t2r_core.generation_backends.load_session` reads:
JSON Lines, one object per ``complete()`` call, in call order::

    {"messages": [...], "replies": ["...", ...], "reply": "...", "model": "ollama/codellama", ...}

``messages`` is the whole conversation (the replay backend checks it against
the new request unless ``llm.replay_lenient``), ``replies`` the ``n`` replies,
``reply`` the first of them, ``model`` the litellm model string. The extra keys
(``requested``, ``n``, ``temperature``, ``context``, ``usage``) are ignored by
the replay backend and kept for people reading the file. Failed calls are not
written (there is nothing to replay).

The first write of a process to a path starts the file afresh; later writes of
the same process (other backends too, e.g. the next iteration of a run)
append, so one ``t2r run`` records one session.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["SessionRecorder", "session_entry"]

_started: set[str] = set()
_lock = threading.Lock()


def session_entry(record: Any) -> dict[str, Any]:
    """The replayable entry for a :class:`~t2r_litellm.backend.CallRecord`."""
    return {
        "messages": record.messages,
        "replies": list(record.replies),
        "reply": record.replies[0] if record.replies else "",
        "model": record.model,
        "requested": record.requested,
        "api_base": record.api_base,
        "n": record.n,
        "temperature": record.temperature,
        "max_tokens": record.max_tokens,
        "context": {k: v for k, v in record.context.items() if isinstance(v, (str, int, float, bool, type(None)))},
        "usage": record.usage,
        "recorded_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(record.started_at or time.time())),
    }


class SessionRecorder:
    """Appends one JSON line per successful call to ``path``."""

    def __init__(self, path: str | os.PathLike[str], *, model: str = "", requested: str = "") -> None:
        self.path = Path(path).expanduser()
        self.model = model
        self.requested = requested

    def write(self, record: Any) -> None:
        line = json.dumps(session_entry(record), default=str, ensure_ascii=False) + "\n"
        key = str(self.path.resolve())
        with _lock:
            mode = "a" if key in _started else "w"
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open(mode, encoding="utf-8") as f:
                f.write(line)
                f.flush()
                os.fsync(f.fileno())
            _started.add(key)
