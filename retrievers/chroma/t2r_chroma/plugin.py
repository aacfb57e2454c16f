"""Entry point ``t2r_chroma``: registers the ``chroma`` retriever.

Nothing heavy is imported here: the store (chromadb, sentence-transformers,
torch) is imported when the factory is called, and the embedding model is
loaded on the first query or write.
"""

from __future__ import annotations

from typing import Any

from t2r_core import hookimpl


def _factory(config: Any) -> Any:
    from t2r_chroma.store import ChromaRetriever

    return ChromaRetriever.from_config(config)


@hookimpl
def register_retrievers(register: Any) -> None:
    register(
        "chroma",
        _factory,
        description="persistent Chroma store, sentence-transformers embeddings (all-MiniLM-L6-v2, offline)",
    )
