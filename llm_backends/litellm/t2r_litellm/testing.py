"""A small scripted LLM provider over real HTTP on 127.0.0.1 (ephemeral port), for tests and benchmarks.

Speaks the OpenAI chat-completions API (``POST /v1/chat/completions``, with
``n``, ``usage``), Ollama's API (``POST /api/chat``, ``POST /api/generate``) and
Anthropic's messages API (``POST /v1/messages``).
Tests queue responses with :meth:`FakeProvider.push`; with nothing queued the
server answers ``default_reply``. Every request is kept in ``requests``.
"""

from __future__ import annotations

import json
import socket
import threading
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Step:
    """One scripted answer: an HTTP status with an error body, a delay, or replies."""

    status: int = 200
    replies: list[str] | None = None  # choice texts; cycled to fill ``n``
    error: str = ""
    delay: float = 0.0
    headers: dict[str, str] = field(default_factory=dict)
    max_choices: int | None = None  # answer at most this many choices (a server that ignores ``n``)


@dataclass
class Request:
    path: str
    headers: dict[str, str]
    body: dict[str, Any]


class FakeProvider:
    """Start with :meth:`start` (or as a context manager); ``url`` is ``http://127.0.0.1:<port>``."""

    def __init__(self, default_reply: str = "hello from the fake provider") -> None:
        self.default_reply = default_reply
        self.steps: deque[Step] = deque()
        self.requests: list[Request] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._server: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ control
    def push(self, *steps: Step) -> None:
        with self._lock:
            self.steps.extend(steps)

    def _next(self) -> Step:
        with self._lock:
            return self.steps.popleft() if self.steps else Step(replies=[self.default_reply])

    @property
    def url(self) -> str:
        assert self._server is not None
        return f"http://127.0.0.1:{self._server.server_port}"

    def start(self) -> FakeProvider:
        provider = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args: Any) -> None:  # quiet
                pass

            def setup(self) -> None:
                super().setup()
                # headers and body go out as two writes: without this, Nagle + delayed ACK add 40 ms
                self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

            def do_GET(self) -> None:
                if self.path.rstrip("/").endswith("/models") or self.path.startswith("/api/tags"):
                    self._json(200, {"object": "list", "data": [{"id": "test-model", "object": "model"}], "models": []})
                else:
                    self._json(404, {"error": {"message": f"no route {self.path}", "type": "not_found"}})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(length) if length else b""
                try:
                    body = json.loads(raw or b"{}")
                except ValueError:
                    body = {"_raw": raw.decode("utf-8", "replace")}
                with provider._lock:
                    provider.requests.append(Request(self.path, {k.lower(): v for k, v in self.headers.items()}, body))
                if self.path.startswith("/api/show"):  # Ollama model info (litellm asks for the context length)
                    self._json(200, {"details": {"family": "llama"}, "model_info": {"llama.context_length": 16384}})
                    return
                step = provider._next()
                if step.delay and provider._stop.wait(step.delay):
                    return
                if step.status != 200:
                    kind = {401: "invalid_request_error", 429: "rate_limit_error"}.get(step.status, "server_error")
                    code = "invalid_api_key" if step.status == 401 else None
                    err = {"error": {"message": step.error or f"scripted HTTP {step.status}", "type": kind, "code": code}}
                    self._json(step.status, err, step.headers)
                    return
                replies = step.replies or [provider.default_reply]
                if self.path.startswith("/api/chat"):
                    self._json(200, _ollama_chat(body, replies[0]))
                elif self.path.startswith("/api/generate"):
                    self._json(200, _ollama_generate(body, replies[0]))
                elif self.path.rstrip("/").endswith("/v1/messages"):
                    self._json(200, _anthropic_messages(body, replies[0]))
                elif self.path.rstrip("/").endswith("/chat/completions"):
                    n = int(body.get("n") or 1)
                    if step.max_choices is not None:
                        n = min(n, step.max_choices)
                    self._json(200, _openai_chat(body, [replies[i % len(replies)] for i in range(n)]))
                else:
                    self._json(404, {"error": {"message": f"no route {self.path}", "type": "not_found"}})

            def _json(self, status: int, obj: Any, headers: dict[str, str] | None = None) -> None:
                data = json.dumps(obj).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    for k, v in (headers or {}).items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (timeouts)
                    pass

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="fake-provider", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def __enter__(self) -> FakeProvider:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def chat_requests(self) -> list[Request]:
        """The completion requests (without model-info look-ups such as Ollama's /api/show)."""
        return [r for r in self.requests if r.path not in {"/v1/models", "/api/show", "/api/tags"}]


def _words(text: str) -> int:
    return max(1, len(text.split()))


def _prompt_tokens(body: dict[str, Any]) -> int:
    msgs = body.get("messages") or [{"content": body.get("prompt", "")}]
    return sum(_words(str(m.get("content", ""))) for m in msgs)


def _openai_chat(body: dict[str, Any], texts: list[str]) -> dict[str, Any]:
    completion = sum(_words(t) for t in texts)
    prompt = _prompt_tokens(body)
    return {
        "id": "chatcmpl-fake",
        "object": "chat.completion",
        "created": 1700000000,
        "model": body.get("model", "test-model"),
        "choices": [
            {"index": i, "message": {"role": "assistant", "content": t}, "finish_reason": "stop"} for i, t in enumerate(texts)
        ],
        "usage": {"prompt_tokens": prompt, "completion_tokens": completion, "total_tokens": prompt + completion},
    }


def _ollama_chat(body: dict[str, Any], text: str) -> dict[str, Any]:
    return {
        "model": body.get("model", "codellama"),
        "created_at": "2024-01-01T00:00:00Z",
        "message": {"role": "assistant", "content": text},
        "done": True,
        "done_reason": "stop",
        "prompt_eval_count": _prompt_tokens(body),
        "eval_count": _words(text),
    }


def _ollama_generate(body: dict[str, Any], text: str) -> dict[str, Any]:
    return {
        "model": body.get("model", "codellama"),
        "created_at": "2024-01-01T00:00:00Z",
        "response": text,
        "done": True,
        "done_reason": "stop",
        "prompt_eval_count": _prompt_tokens(body),
        "eval_count": _words(text),
    }


def _anthropic_messages(body: dict[str, Any], text: str) -> dict[str, Any]:
    prompt = _prompt_tokens(body) + (_words(str(body.get("system", ""))) if body.get("system") else 0)
    return {
        "id": "msg_fake",
        "type": "message",
        "role": "assistant",
        "model": body.get("model", "claude"),
        "content": [{"type": "text", "text": text}],
        "stop_reason": "end_turn",
        "stop_sequence": None,
        "usage": {"input_tokens": prompt, "output_tokens": _words(text)},
    }
