"""The litellm backend: one class, :class:`LiteLLMBackend`, implementing ``LLMBackend``.

litellm is imported inside :meth:`LiteLLMBackend.complete` only, after the
offline switches (``LITELLM_LOCAL_MODEL_COST_MAP``, ``LITELLM_OFFLINE_MODE``)
are set unless the user set them. litellm's own retries are off
(``max_retries=0``, ``num_retries=0``); this module retries rate limits, 5xx,
timeouts and refused connections with a small capped exponential backoff, never
authentication errors, and turns every failure into
:class:`t2r_core.errors.LLMError` naming the model, the base URL and the env var
to set. Every call is recorded (:class:`CallRecord`: messages, replies, model,
tokens, cost, latency) in :attr:`LiteLLMBackend.calls`, handed to ``on_call``
callbacks and, with ``llm.record``, appended to a replayable session file.
"""

from __future__ import annotations

import os
import re
import threading
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from t2r_core.errors import LLMError
from t2r_litellm.routes import ALT_KEY_ENV, DEFAULT_BASE, KEY_ENV, KEYLESS, N_NATIVE, Route, resolve

__all__ = ["CallRecord", "LiteLLMBackend", "import_litellm", "OFFLINE_ENV"]

# Set (unless already set) before litellm is imported: no cost-map download, no catalog fetches.
OFFLINE_ENV: dict[str, str] = {"LITELLM_LOCAL_MODEL_COST_MAP": "True", "LITELLM_OFFLINE_MODE": "true"}

# Backoff between our retries: base * 2**attempt seconds, capped; env vars make tests quick.
DEFAULT_BACKOFF_BASE = 0.5
DEFAULT_BACKOFF_MAX = 8.0
PLACEHOLDER_KEY = "sk-no-key-needed"

_import_lock = threading.Lock()


def import_litellm() -> Any:
    """Import litellm with the offline switches on and its console chatter off."""
    with _import_lock:
        for key, value in OFFLINE_ENV.items():
            os.environ.setdefault(key, value)
        # pydantic's note about litellm's own ReadOnly TypedDicts (Ollama) is noise for our users
        warnings.filterwarnings("ignore", message=r".*using the `ReadOnly` qualifier", category=UserWarning)
        import litellm

        litellm.suppress_debug_info = True
        litellm.telemetry = False
        return litellm


@dataclass
class CallRecord:
    """One ``complete()`` call: what was sent, what came back, and what it cost.

    ``model`` is the litellm model string actually called, ``requested`` what the
    user named (an alias or the same string). Token counts are summed over the
    HTTP requests the call needed; ``cost_usd`` is ``None`` when litellm does not
    know the model's price. ``latency_s`` is wall time including retries.
    """

    model: str
    requested: str
    provider: str
    api_base: str | None
    messages: list[dict[str, Any]]
    replies: list[str] = field(default_factory=list)
    n: int = 1
    temperature: float = 0.7
    max_tokens: int | None = None
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    cost_usd: float | None = None
    latency_s: float = 0.0
    requests: int = 0  # HTTP requests that got an answer
    attempts: int = 0  # HTTP requests tried, retries included
    retries: int = 0
    context: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    started_at: float = 0.0  # unix time

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["context"] = {k: v for k, v in self.context.items() if isinstance(v, (str, int, float, bool, type(None)))}
        return d

    @property
    def usage(self) -> dict[str, Any]:
        """Tokens and cost in the shape a transcript line carries."""
        return {
            "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens,
            "total_tokens": self.total_tokens,
            "cost_usd": self.cost_usd,
            "latency_s": round(self.latency_s, 4),
        }


class _Failure(Exception):
    """One failed HTTP request, classified."""

    def __init__(self, kind: str, detail: str, *, retryable: bool, status: int | None = None, retry_after: float | None = None) -> None:
        super().__init__(detail)
        self.kind = kind
        self.detail = detail
        self.retryable = retryable
        self.status = status
        self.retry_after = retry_after


def _env_float(name: str, default: float) -> float:
    raw = os.environ.get(name)
    if raw is None:
        return default
    try:
        return max(0.0, float(raw))
    except ValueError:
        return default


class LiteLLMBackend:
    """An :class:`~t2r_core.protocols.LLMBackend` for any litellm model string.

    ``config`` is a :class:`t2r_core.config.LLMConfig`. ``on_call`` callbacks
    (also addable later with :meth:`add_listener`) receive each
    :class:`CallRecord`, failed calls too (``error`` set).
    """

    def __init__(
        self,
        config: Any,
        *,
        on_call: Callable[[CallRecord], None] | None = None,
        backoff_base: float | None = None,
        backoff_max: float | None = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.config = config
        self.route: Route = resolve(config.model, config.aliases)
        self.name = "litellm"
        self.model = self.route.model
        self.calls: list[CallRecord] = []
        self._listeners: list[Callable[[CallRecord], None]] = [on_call] if on_call else []
        self.backoff_base = backoff_base if backoff_base is not None else _env_float("T2R_LITELLM_BACKOFF", DEFAULT_BACKOFF_BASE)
        self.backoff_max = backoff_max if backoff_max is not None else _env_float("T2R_LITELLM_BACKOFF_MAX", DEFAULT_BACKOFF_MAX)
        self._sleep = sleep
        self._lock = threading.Lock()
        self._recorder = None
        if getattr(config, "record", None):
            from t2r_litellm.session import SessionRecorder

            self._recorder = SessionRecorder(config.record, model=self.route.model, requested=self.route.requested)

    # ------------------------------------------------------------------ public
    def __repr__(self) -> str:
        alias = f" (alias {self.route.requested!r})" if self.route.is_alias else ""
        return f"LiteLLMBackend({self.route.model!r}{alias}, api_base={self.config.api_base!r})"

    @property
    def last_call(self) -> CallRecord | None:
        """The most recent call's record, or ``None`` before the first call."""
        with self._lock:
            return self.calls[-1] if self.calls else None

    @property
    def last_model(self) -> str:
        """The litellm model string called (read by the generation code for its transcript)."""
        return self.route.model

    # the generation code shows a backend's ``last_note`` to the user; a real model needs none
    last_note = ""

    def add_listener(self, fn: Callable[[CallRecord], None]) -> None:
        """Call ``fn(record)`` after every call (the generation code's transcript hook)."""
        self._listeners.append(fn)

    def usage_totals(self) -> dict[str, Any]:
        """Tokens, cost (``None`` if any call's cost is unknown) and latency over all calls."""
        with self._lock:
            calls = list(self.calls)
        costs = [c.cost_usd for c in calls if c.error is None]
        return {
            "calls": len(calls),
            "prompt_tokens": sum(c.prompt_tokens for c in calls),
            "completion_tokens": sum(c.completion_tokens for c in calls),
            "total_tokens": sum(c.total_tokens for c in calls),
            "cost_usd": None if any(c is None for c in costs) else round(sum(costs), 6),  # type: ignore[arg-type]
            "latency_s": round(sum(c.latency_s for c in calls), 4),
        }

    def complete(
        self,
        messages: list[dict[str, str]],
        *,
        n: int = 1,
        temperature: float = 0.7,
        max_tokens: int | None = None,
        context: Mapping[str, Any] | None = None,
    ) -> list[str]:
        """Return ``n`` replies to ``messages``; raise :class:`LLMError` on failure."""
        if n < 1:
            raise ValueError("n must be >= 1")
        max_tokens = max_tokens if max_tokens is not None else self.config.max_tokens
        rec = CallRecord(
            model=self.route.model,
            requested=self.route.requested,
            provider=self.route.provider,
            api_base=self.config.api_base,
            messages=[dict(m) for m in messages],
            n=n,
            temperature=temperature,
            max_tokens=max_tokens,
            context=dict(context or {}),
            started_at=time.time(),
        )
        t0 = time.perf_counter()
        try:
            api_key = self._api_key()
            litellm = import_litellm()
            costs: list[float | None] = []
            if self.route.provider in N_NATIVE and n > 1:
                while len(rec.replies) < n:
                    want = n - len(rec.replies)
                    got = self._request(litellm, rec, api_key, want, temperature, max_tokens, costs)
                    if not got:
                        raise LLMError(self._message("no_choices", f"the server returned no choices for n={want}"))
                    rec.replies.extend(got[:want])
            else:
                for _ in range(n):
                    got = self._request(litellm, rec, api_key, 1, temperature, max_tokens, costs)
                    if not got:
                        raise LLMError(self._message("no_choices", "the server returned no choices"))
                    rec.replies.append(got[0])
            rec.cost_usd = None if not costs or any(c is None for c in costs) else float(sum(costs))  # type: ignore[arg-type]
        except LLMError as exc:
            rec.error = exc.message
            self._finish(rec, t0)
            raise
        except Exception as exc:  # never let a provider library's exception escape unclassified
            rec.error = f"{type(exc).__name__}: {exc}"
            self._finish(rec, t0)
            raise LLMError(self._message("error", f"{type(exc).__name__}: {exc}"), model=self.route.model) from exc
        self._finish(rec, t0)
        return list(rec.replies)

    # ----------------------------------------------------------------- helpers
    def _finish(self, rec: CallRecord, t0: float) -> None:
        rec.latency_s = time.perf_counter() - t0
        with self._lock:
            self.calls.append(rec)
        if self._recorder is not None and rec.error is None:
            self._recorder.write(rec)
        for fn in list(self._listeners):
            try:
                fn(rec)
            except Exception:  # a broken listener must not lose the reply
                pass

    @property
    def base_url(self) -> str:
        """The base URL a request goes to (for messages)."""
        return self.config.api_base or DEFAULT_BASE.get(self.route.provider, f"{self.route.provider}'s default endpoint")

    @property
    def key_env(self) -> str | None:
        """The env var the API key is read from."""
        return self.config.api_key_env or KEY_ENV.get(self.route.provider)

    def _api_key(self) -> str | None:
        env = self.config.api_key_env
        if env:
            value = os.environ.get(env)
            if not value:
                raise LLMError(
                    self._message("auth", f"llm.api_key_env names {env}, but {env} is not set"),
                    model=self.route.model,
                    env_var=env,
                )
            return value
        provider = self.route.provider
        default_env = KEY_ENV.get(provider)
        value = os.environ.get(default_env) if default_env else None
        if value:
            return value
        for alt in ALT_KEY_ENV.get(provider, ()):
            if os.environ.get(alt):
                return os.environ[alt] if alt == "HF_TOKEN" else None  # litellm reads the others itself
        if provider in KEYLESS:
            return None
        if self.config.api_base:
            # a local OpenAI-compatible server (vLLM, TGI, llama.cpp) usually wants no key,
            # but the OpenAI client refuses to start without one
            return PLACEHOLDER_KEY
        if default_env:
            raise LLMError(
                self._message("auth", f"no API key: {default_env} is not set"),
                model=self.route.model,
                env_var=default_env,
            )
        return None

    def _request(
        self,
        litellm: Any,
        rec: CallRecord,
        api_key: str | None,
        n: int,
        temperature: float,
        max_tokens: int | None,
        costs: list[float | None],
    ) -> list[str]:
        """One HTTP request (with our retries); returns its choices' texts."""
        kwargs: dict[str, Any] = {
            "model": self.route.call_model,
            "messages": rec.messages,
            "temperature": temperature,
            "timeout": self.config.timeout,
            "max_retries": 0,
            "num_retries": 0,
            "drop_params": True,
        }
        if n > 1:
            kwargs["n"] = n
        if max_tokens is not None:
            kwargs["max_tokens"] = max_tokens
        if self.config.api_base:
            kwargs["api_base"] = self.config.api_base
        if api_key:
            kwargs["api_key"] = api_key
        attempts = 1 + int(self.config.max_retries)
        last: _Failure | None = None
        for attempt in range(attempts):
            rec.attempts += 1
            try:
                resp = litellm.completion(**kwargs)
            except Exception as exc:
                last = self._classify(litellm, exc)
                if not last.retryable or attempt == attempts - 1:
                    break
                rec.retries += 1
                self._sleep(self._delay(attempt, last.retry_after))
                continue
            rec.requests += 1
            self._account(litellm, rec, resp, costs)
            return [_choice_text(c) for c in (getattr(resp, "choices", None) or [])]
        assert last is not None
        tried = f" after {rec.attempts} attempts" if last.retryable and attempts > 1 else ""
        raise LLMError(
            self._message(last.kind, last.detail + tried, status=last.status),
            retryable=last.retryable,
            model=self.route.model,
            api_base=self.base_url,
            env_var=self._env_for(last.kind),
            status=last.status,
            failure=last.kind,
        )

    def _delay(self, attempt: int, retry_after: float | None) -> float:
        delay = min(self.backoff_max, self.backoff_base * (2**attempt))
        if retry_after is not None:
            delay = min(self.backoff_max, max(delay, retry_after))
        return delay

    def _account(self, litellm: Any, rec: CallRecord, resp: Any, costs: list[float | None]) -> None:
        usage = getattr(resp, "usage", None)
        if usage is not None:
            rec.prompt_tokens += int(getattr(usage, "prompt_tokens", 0) or 0)
            rec.completion_tokens += int(getattr(usage, "completion_tokens", 0) or 0)
            rec.total_tokens += int(getattr(usage, "total_tokens", 0) or 0)
        cost: float | None = None
        hidden = getattr(resp, "_hidden_params", None) or {}
        if isinstance(hidden, Mapping) and "response_cost" in hidden:
            # litellm already priced the response (None: it does not know the model's price)
            raw = hidden["response_cost"]
            cost = float(raw) if raw is not None else None
        else:
            try:
                cost = float(litellm.completion_cost(completion_response=resp))
            except Exception:
                cost = None
        costs.append(cost)

    # ---------------------------------------------------------- classification
    def _classify(self, litellm: Any, exc: BaseException) -> _Failure:
        status = getattr(exc, "status_code", None)
        status = status if isinstance(status, int) else None
        text = _short(str(exc))
        retry_after = _retry_after(exc)
        names = {c.__name__ for c in type(exc).__mro__}
        if _refused(exc):
            return _Failure("connection", f"could not connect ({_root_reason(exc)})", retryable=True)
        if "AuthenticationError" in names or status == 401:
            return _Failure("auth", f"authentication failed (HTTP 401): {text}", retryable=False, status=401)
        if "PermissionDeniedError" in names or status == 403:
            return _Failure("auth", f"permission denied (HTTP 403): {text}", retryable=False, status=403)
        if "Timeout" in names or "APITimeoutError" in names or isinstance(exc, TimeoutError):
            return _Failure("timeout", f"no reply within {self.config.timeout:g} s", retryable=True, status=status)
        if "RateLimitError" in names or status == 429:
            return _Failure("rate_limit", f"rate limited (HTTP 429): {text}", retryable=True, status=429, retry_after=retry_after)
        if "ContextWindowExceededError" in names:
            return _Failure("context", f"prompt too long for the model's context window: {text}", retryable=False, status=status)
        if "NotFoundError" in names or status == 404:
            return _Failure("not_found", f"model or endpoint not found (HTTP 404): {text}", retryable=False, status=404)
        if status is not None and status >= 500 or names & {"InternalServerError", "ServiceUnavailableError", "BadGatewayError"}:
            code = f"HTTP {status}" if status else "server error"
            return _Failure("server", f"server error ({code}): {text}", retryable=True, status=status, retry_after=retry_after)
        if "APIConnectionError" in names:
            return _Failure("connection", f"connection failed: {text}", retryable=True, status=status)
        if "BadRequestError" in names or status == 400:
            return _Failure("bad_request", f"request rejected (HTTP 400): {text}", retryable=False, status=status)
        return _Failure("error", f"{type(exc).__name__}: {text}", retryable=False, status=status)

    def _env_for(self, kind: str) -> str | None:
        return {
            "auth": self.key_env,
            "connection": "T2R_LLM__API_BASE",
            "timeout": "T2R_LLM__TIMEOUT",
            "rate_limit": "T2R_LLM__MAX_RETRIES",
            "server": "T2R_LLM__MAX_RETRIES",
            "not_found": "T2R_LLM__MODEL",
        }.get(kind, "T2R_LLM__MODEL")

    def _message(self, kind: str, detail: str, *, status: int | None = None) -> str:
        r = self.route
        who = f"model {r.model!r}" + (f" (alias {r.requested!r})" if r.is_alias else "")
        head = f"LLM call to {who} at {self.base_url} failed: {detail}."
        key_env = self.key_env
        if kind == "auth":
            if key_env:
                hint = (
                    f"Set {key_env} to a valid API key"
                    + ("" if self.config.api_key_env else " (or name the env var that holds it with llm.api_key_env / T2R_LLM__API_KEY_ENV)")
                    + "."
                )
            else:
                hint = "Name the env var that holds the API key with llm.api_key_env / T2R_LLM__API_KEY_ENV."
        elif kind == "connection":
            hint = "Is the server running? Set its base URL with llm.api_base / T2R_LLM__API_BASE."
        elif kind == "timeout":
            hint = f"Raise llm.timeout (T2R_LLM__TIMEOUT, now {self.config.timeout:g} s) or check the server at {self.base_url}."
        elif kind in {"rate_limit", "server"}:
            hint = f"Try again later or raise llm.max_retries (T2R_LLM__MAX_RETRIES, now {self.config.max_retries})."
        elif kind == "not_found":
            hint = "Check the model name (llm.model / T2R_LLM__MODEL / --llm) and llm.api_base / T2R_LLM__API_BASE."
        elif kind == "context":
            hint = "Lower llm.max_tokens (T2R_LLM__MAX_TOKENS) or use a model with a larger context."
        else:
            hint = "Check llm.model (T2R_LLM__MODEL / --llm) and llm.api_base (T2R_LLM__API_BASE)."
        return f"{head} {hint}"


def _choice_text(choice: Any) -> str:
    msg = getattr(choice, "message", None)
    content = getattr(msg, "content", None) if msg is not None else None
    if content is None:
        content = getattr(choice, "text", None)
    return content or ""


def _chain(exc: BaseException) -> list[BaseException]:
    out: list[BaseException] = []
    cur: BaseException | None = exc
    while cur is not None and cur not in out and len(out) < 12:
        out.append(cur)
        cur = cur.__cause__ or cur.__context__
    return out


def _refused(exc: BaseException) -> bool:
    for e in _chain(exc):
        if isinstance(e, ConnectionRefusedError):
            return True
        name = type(e).__name__
        if name == "ConnectError" and type(e).__module__.startswith("httpx"):
            return True
        if name == "ClientConnectorError":  # aiohttp
            return True
    text = str(exc).lower()
    return "connection refused" in text or "connection error." in text or "cannot connect" in text


def _root_reason(exc: BaseException) -> str:
    for e in reversed(_chain(exc)):
        if isinstance(e, OSError) and (e.strerror or str(e)):
            return _short(e.strerror or str(e))
    return "connection refused"


def _retry_after(exc: BaseException) -> float | None:
    response = getattr(exc, "response", None)
    headers = getattr(response, "headers", None) if response is not None else None
    if headers is None:
        return None
    try:
        raw = headers.get("retry-after")
        return float(raw) if raw is not None else None
    except (TypeError, ValueError):
        return None


_NOISE = re.compile(r"^(?:litellm\.)?(?:\w+(?:Error|Exception)\s*[:-]\s*)+")


def _short(text: str, limit: int = 300) -> str:
    """The provider's own words, without litellm's repeated class-name prefixes."""
    text = " ".join(text.split())
    text = _NOISE.sub("", text) or text
    return text if len(text) <= limit else text[: limit - 3] + "..."
