"""The litellm backend against a real HTTP server on 127.0.0.1 (a fake provider, never a fake litellm)."""

from __future__ import annotations

import socket

import pytest
from t2r_litellm.backend import LiteLLMBackend
from t2r_litellm.testing import FakeProvider, Step

from t2r_core.config import LLMConfig
from t2r_core.errors import LLMError

MESSAGES = [
    {"role": "system", "content": "You write reward functions."},
    {"role": "user", "content": "Make the pendulum stand up."},
]


def _backend(provider: FakeProvider, model: str = "openai/test-model", *, v1: bool = True, **kw) -> LiteLLMBackend:
    base = provider.url + ("/v1" if v1 else "")
    cfg = LLMConfig(model=model, api_base=base, timeout=kw.pop("timeout", 10.0), max_retries=kw.pop("max_retries", 3), **kw)
    return LiteLLMBackend(cfg)


def test_completion_and_record(provider: FakeProvider) -> None:
    provider.push(Step(replies=["def compute_dense_reward(self, action):\n    return 0.0"]))
    backend = _backend(provider)
    out = backend.complete(MESSAGES, n=1, temperature=0.7, max_tokens=64, context={"task_id": "x/y", "stage": "generate"})
    assert out == ["def compute_dense_reward(self, action):\n    return 0.0"]
    (req,) = provider.chat_requests()
    assert req.path == "/v1/chat/completions"
    assert req.body["model"] == "test-model"
    assert req.body["messages"] == MESSAGES
    assert req.body["temperature"] == 0.7
    assert req.body["max_tokens"] == 64
    rec = backend.last_call
    assert rec is not None and rec.error is None
    assert rec.replies == out and rec.messages == MESSAGES
    assert rec.model == "openai/test-model" and rec.requested == "openai/test-model"
    assert rec.prompt_tokens > 0 and rec.completion_tokens > 0
    assert rec.total_tokens == rec.prompt_tokens + rec.completion_tokens
    assert rec.latency_s > 0 and rec.requests == 1 and rec.retries == 0
    assert rec.context["task_id"] == "x/y"
    assert backend.usage_totals()["calls"] == 1
    d = rec.to_dict()
    assert d["replies"] == out and d["total_tokens"] == rec.total_tokens
    assert rec.usage["total_tokens"] == rec.total_tokens and "cost_usd" in rec.usage


def test_n_greater_than_one_single_request(provider: FakeProvider) -> None:
    provider.push(Step(replies=["a", "b", "c"]))
    backend = _backend(provider)
    out = backend.complete(MESSAGES, n=3)
    assert out == ["a", "b", "c"]
    (req,) = provider.chat_requests()
    assert req.body["n"] == 3
    assert backend.last_call.requests == 1


def test_n_fills_up_when_server_returns_fewer(provider: FakeProvider) -> None:
    # a server that ignores n (answers one choice) is asked again for the rest
    provider.push(Step(replies=["one"], max_choices=1), Step(replies=["two", "three"]))
    backend = _backend(provider)
    out = backend.complete(MESSAGES, n=3)
    assert out == ["one", "two", "three"]
    assert [r.body.get("n") for r in provider.chat_requests()] == [3, 2]
    assert backend.last_call.requests == 2


def test_ollama_route_n_requests(provider: FakeProvider) -> None:
    provider.push(Step(replies=["first"]), Step(replies=["second"]))
    backend = _backend(provider, "ollama/codellama", v1=False)
    out = backend.complete(MESSAGES, n=2)
    assert out == ["first", "second"]
    reqs = provider.chat_requests()
    assert [r.path for r in reqs] == ["/api/generate", "/api/generate"]
    assert reqs[0].body["model"] == "codellama"
    assert "authorization" not in reqs[0].headers  # a local Ollama needs no key
    rec = backend.last_call
    assert rec.requests == 2 and rec.prompt_tokens > 0


def test_ollama_chat_route_and_alias(provider: FakeProvider) -> None:
    provider.push(Step(replies=["def compute_dense_reward(self, action):\n    return 1.0"]))
    backend = _backend(provider, "codellama-34b-instruct", v1=False)
    assert backend.model == "ollama_chat/codellama:34b-instruct"
    out = backend.complete(MESSAGES)
    assert out[0].startswith("def compute_dense_reward")
    (req,) = provider.chat_requests()
    assert req.path == "/api/chat"
    assert req.body["model"] == "codellama:34b-instruct"
    assert req.body["messages"][-1]["content"] == MESSAGES[-1]["content"]
    assert backend.last_call.requested == "codellama-34b-instruct"


def test_config_alias_overrides_builtin(provider: FakeProvider) -> None:
    provider.push(Step(replies=["ok"]))
    backend = _backend(provider, "gpt-4", aliases={"gpt-4": "openai/gpt-4-0314"})
    assert backend.model == "openai/gpt-4-0314"
    assert backend.complete(MESSAGES) == ["ok"]
    assert provider.chat_requests()[0].body["model"] == "gpt-4-0314"


@pytest.mark.parametrize("model", ["hosted_vllm/codellama/CodeLlama-34b-Instruct-hf", "huggingface/meta-llama/Llama-2-7b-chat-hf"])
def test_vllm_and_tgi_routes(provider: FakeProvider, model: str) -> None:
    provider.push(Step(replies=["from " + model.split("/")[0]]))
    backend = _backend(provider, model, v1=model.startswith("hosted_vllm"))
    assert backend.complete(MESSAGES) == ["from " + model.split("/")[0]]
    (req,) = provider.chat_requests()
    assert req.path.endswith("/chat/completions")
    assert req.body["model"] == model.split("/", 1)[1]


def test_bare_openai_names_get_priced_and_routed(provider: FakeProvider) -> None:
    provider.push(Step(replies=["x", "y"]), Step(replies=["z"]))
    gpt4 = _backend(provider, "gpt-4")
    assert gpt4.complete(MESSAGES, n=2) == ["x", "y"]
    assert provider.chat_requests()[0].body["model"] == "gpt-4"
    assert gpt4.last_call.cost_usd is not None and gpt4.last_call.cost_usd > 0  # litellm's local price table
    # a retired snapshot is no longer in litellm's table: still routed to OpenAI
    paper = _backend(provider, "gpt-4", aliases={"gpt-4": "gpt-4-0314"})
    assert paper.complete(MESSAGES) == ["z"]
    assert provider.chat_requests()[1].body["model"] == "gpt-4-0314"
    assert paper.last_call.requested == "gpt-4" and paper.last_call.model == "gpt-4-0314"


@pytest.mark.parametrize("model", ["claude-3-haiku-20240307", "anthropic/claude-3-5-sonnet-20240620"])
def test_anthropic_route(provider: FakeProvider, model: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ANTHROPIC_API_KEY", "sk-ant-test")
    provider.push(Step(replies=["from claude"]), Step(replies=["again"]))
    backend = _backend(provider, model, v1=False)
    assert backend.complete(MESSAGES, n=2) == ["from claude", "again"]  # no native n: two requests
    reqs = provider.chat_requests()
    assert [r.path for r in reqs] == ["/v1/messages"] * 2
    assert reqs[0].headers["x-api-key"] == "sk-ant-test"
    assert reqs[0].body["model"] == model.split("/")[-1]
    assert backend.last_call.prompt_tokens > 0


def test_401_is_not_retried_and_says_what_to_set(provider: FakeProvider) -> None:
    provider.push(Step(status=401, error="Incorrect API key provided"))
    backend = _backend(provider, max_retries=3)
    with pytest.raises(LLMError) as info:
        backend.complete(MESSAGES)
    msg = info.value.message
    assert len(provider.chat_requests()) == 1  # no retry
    assert "openai/test-model" in msg
    assert provider.url + "/v1" in msg
    assert "OPENAI_API_KEY" in msg and "401" in msg
    assert info.value.retryable is False
    rec = backend.last_call
    assert rec.error and rec.attempts == 1


def test_401_with_named_key_env(provider: FakeProvider, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MY_LLM_KEY", "sk-wrong")
    provider.push(Step(status=401, error="bad key"))
    backend = _backend(provider, api_key_env="MY_LLM_KEY")
    with pytest.raises(LLMError, match="MY_LLM_KEY"):
        backend.complete(MESSAGES)
    assert provider.chat_requests()[0].headers["authorization"] == "Bearer sk-wrong"


def test_named_key_env_unset_fails_before_any_request(provider: FakeProvider) -> None:
    backend = _backend(provider, api_key_env="T2R_TEST_UNSET_KEY")
    with pytest.raises(LLMError, match="T2R_TEST_UNSET_KEY"):
        backend.complete(MESSAGES)
    assert provider.chat_requests() == []


def test_hosted_model_without_key_fails_fast() -> None:
    backend = LiteLLMBackend(LLMConfig(model="gpt-4"))
    with pytest.raises(LLMError) as info:
        backend.complete(MESSAGES)
    assert "OPENAI_API_KEY" in info.value.message and "'gpt-4'" in info.value.message
    assert "api.openai.com" in info.value.message


def test_500_then_success_is_retried(provider: FakeProvider) -> None:
    provider.push(Step(status=500, error="overloaded"), Step(status=503), Step(replies=["finally"]))
    backend = _backend(provider, max_retries=3)
    assert backend.complete(MESSAGES) == ["finally"]
    assert len(provider.chat_requests()) == 3
    rec = backend.last_call
    assert rec.retries == 2 and rec.attempts == 3 and rec.error is None


def test_429_is_retried(provider: FakeProvider) -> None:
    provider.push(Step(status=429, error="slow down", headers={"Retry-After": "0"}), Step(replies=["ok"]))
    backend = _backend(provider)
    assert backend.complete(MESSAGES) == ["ok"]
    assert backend.last_call.retries == 1


def test_500_gives_up_after_max_retries(provider: FakeProvider) -> None:
    provider.push(*[Step(status=500, error="down")] * 3)
    backend = _backend(provider, max_retries=2)
    with pytest.raises(LLMError) as info:
        backend.complete(MESSAGES)
    assert len(provider.chat_requests()) == 3
    assert "after 3 attempts" in info.value.message
    assert "T2R_LLM__MAX_RETRIES" in info.value.message
    assert info.value.retryable is True


def test_timeout(provider: FakeProvider) -> None:
    provider.push(Step(delay=5.0, replies=["late"]), Step(delay=5.0, replies=["late"]))
    backend = _backend(provider, timeout=0.5, max_retries=1)
    with pytest.raises(LLMError) as info:
        backend.complete(MESSAGES)
    msg = info.value.message
    # the explicit timeout fired (not the server's 5 s delay): the error says so, and both attempts were made
    assert "no reply within 0.5 s" in msg and "T2R_LLM__TIMEOUT" in msg and provider.url in msg
    assert len(provider.chat_requests()) == 2  # retried once


def test_timeout_then_success(provider: FakeProvider) -> None:
    provider.push(Step(delay=5.0, replies=["late"]), Step(replies=["in time"]))
    backend = _backend(provider, timeout=0.5, max_retries=2)
    assert backend.complete(MESSAGES) == ["in time"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("model", ["openai/test-model", "ollama/codellama"])
def test_connection_refused(model: str) -> None:
    base = f"http://127.0.0.1:{_free_port()}"
    backend = LiteLLMBackend(LLMConfig(model=model, api_base=base + ("/v1" if model.startswith("openai") else ""), max_retries=1, timeout=5))
    with pytest.raises(LLMError) as info:
        backend.complete(MESSAGES)
    msg = info.value.message
    assert model in msg and base in msg
    assert "could not connect" in msg and "T2R_LLM__API_BASE" in msg
    assert backend.last_call.attempts == 2  # refused connections are retried


def test_listener_gets_every_call(provider: FakeProvider) -> None:
    seen = []
    backend = _backend(provider, max_retries=0)
    backend.add_listener(seen.append)
    provider.push(Step(replies=["one"]), Step(status=401))
    backend.complete(MESSAGES)
    with pytest.raises(LLMError):
        backend.complete(MESSAGES)
    assert [r.error is None for r in seen] == [True, False]
    assert len(backend.calls) == 2


def test_backoff_is_exponential_and_capped(provider: FakeProvider) -> None:
    delays: list[float] = []
    cfg = LLMConfig(model="openai/test-model", api_base=provider.url + "/v1", max_retries=4)
    backend = LiteLLMBackend(cfg, backoff_base=0.5, backoff_max=1.5, sleep=delays.append)
    provider.push(Step(status=500), Step(status=502), Step(status=429), Step(status=503), Step(replies=["ok"]))
    assert backend.complete(MESSAGES) == ["ok"]
    assert delays == [0.5, 1.0, 1.5, 1.5]


def test_retry_after_is_honoured_up_to_the_cap(provider: FakeProvider) -> None:
    delays: list[float] = []
    cfg = LLMConfig(model="openai/test-model", api_base=provider.url + "/v1", max_retries=2)
    backend = LiteLLMBackend(cfg, backoff_base=0.1, backoff_max=5.0, sleep=delays.append)
    provider.push(Step(status=429, headers={"Retry-After": "3"}), Step(status=429, headers={"Retry-After": "60"}), Step(replies=["ok"]))
    assert backend.complete(MESSAGES) == ["ok"]
    assert delays == [3.0, 5.0]


@pytest.mark.parametrize("status,kind", [(403, "permission denied"), (404, "not found"), (400, "rejected")])
def test_client_errors_are_not_retried(provider: FakeProvider, status: int, kind: str) -> None:
    provider.push(Step(status=status, error=f"scripted {status}"))
    backend = _backend(provider, max_retries=3)
    with pytest.raises(LLMError) as info:
        backend.complete(MESSAGES)
    assert len(provider.chat_requests()) == 1
    assert kind in info.value.message and "openai/test-model" in info.value.message
    assert info.value.details["status"] == status


def test_hf_token_is_used_for_tgi(provider: FakeProvider, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HUGGINGFACE_API_KEY", raising=False)
    monkeypatch.setenv("HF_TOKEN", "hf_test")
    provider.push(Step(replies=["ok"]))
    backend = _backend(provider, "huggingface/meta-llama/Llama-2-7b-chat-hf", v1=False)
    assert backend.complete(MESSAGES) == ["ok"]
    assert provider.chat_requests()[0].headers["authorization"] == "Bearer hf_test"
