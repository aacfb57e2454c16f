"""t2r-chroma: the ``chroma`` few-shot retriever of text2reward.

Importing this package is cheap; chromadb, sentence-transformers and torch
are imported only when a store is first used.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__", "ChromaRetriever"]


def __getattr__(name: str):
    if name == "ChromaRetriever":
        from t2r_chroma.store import ChromaRetriever

        return ChromaRetriever
    raise AttributeError(name)
