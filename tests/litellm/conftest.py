"""Fixtures for the litellm backend tests: offline litellm, a fake provider over real HTTP."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

# litellm must never fetch its cost map or catalogs in tests
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
os.environ.setdefault("LITELLM_OFFLINE_MODE", "true")
# our retry backoff, small so that the retry tests stay quick
os.environ.setdefault("T2R_LITELLM_BACKOFF", "0.05")
os.environ.setdefault("T2R_LITELLM_BACKOFF_MAX", "0.2")

from t2r_litellm.testing import FakeProvider  # noqa: E402  (after the env vars)


@pytest.fixture
def provider() -> Iterator[FakeProvider]:
    with FakeProvider() as p:
        yield p


@pytest.fixture(autouse=True)
def _no_real_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests never see a real key (and never reach a real provider)."""
    for var in (
        "OPENAI_API_KEY", "ANTHROPIC_API_KEY", "ANTHROPIC_AUTH_TOKEN", "HUGGINGFACE_API_KEY", "HF_TOKEN",
        "HOSTED_VLLM_API_KEY", "HOSTED_VLLM_API_BASE", "OPENAI_BASE_URL", "OPENAI_API_BASE", "OLLAMA_API_BASE",
        "OLLAMA_API_KEY", "T2R_CONFIG",
    ):
        monkeypatch.delenv(var, raising=False)
    for var in list(os.environ):
        if var.startswith("T2R_LLM__"):
            monkeypatch.delenv(var, raising=False)
