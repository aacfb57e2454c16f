"""Fixtures for the few-shot retrieval tests: real Chroma stores in temp dirs, offline."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("ANONYMIZED_TELEMETRY", "False")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import pytest  # noqa: E402
from retrieval_examples import make_examples  # noqa: E402

from t2r_core.protocols import RewardExample  # noqa: E402


@pytest.fixture
def examples() -> list[RewardExample]:
    return make_examples()


@pytest.fixture
def store(tmp_path, examples):
    from t2r_chroma.store import ChromaRetriever

    return ChromaRetriever(tmp_path / "pool", seed_examples=examples)
