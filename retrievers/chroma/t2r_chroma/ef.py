"""Our chromadb embedding function, registered with ``@register_embedding_function``.

Registering it means a collection persisted with it can be reopened in a new
process: chromadb rebuilds the function from the stored config (the model
spec) instead of falling back to — and downloading — its default ONNX model.
This module imports chromadb, so import it only when a store is opened.
"""

from __future__ import annotations

from typing import Any

from chromadb.api.types import Documents, EmbeddingFunction, Embeddings, Space
from chromadb.utils.embedding_functions import register_embedding_function

from t2r_chroma.embedding import encode, encode_query, model_spec

EF_NAME = "t2r_sentence_transformer"


@register_embedding_function
class T2REmbeddingFunction(EmbeddingFunction[Documents]):
    """sentence-transformers embeddings of instructions; the model loads lazily, once per process."""

    def __init__(self, model: str | None = None) -> None:
        self.model = model_spec(model)

    def __call__(self, input: Documents) -> Embeddings:
        return encode(list(input), self.model)

    def embed_query(self, input: Documents) -> Embeddings:
        """Query embeddings, cached per process (the same instruction is asked again every iteration)."""
        return encode_query(list(input), self.model)

    @staticmethod
    def name() -> str:
        return EF_NAME

    def default_space(self) -> Space:
        return "cosine"

    def supported_spaces(self) -> list[Space]:
        return ["cosine", "ip", "l2"]

    @staticmethod
    def build_from_config(config: dict[str, Any]) -> T2REmbeddingFunction:
        return T2REmbeddingFunction(config.get("model"))

    def get_config(self) -> dict[str, Any]:
        return {"model": self.model}

    def validate_config_update(self, old_config: dict[str, Any], new_config: dict[str, Any]) -> None:
        if model_spec(old_config.get("model")) != model_spec(new_config.get("model")):
            raise ValueError("changing the embedding model needs a rebuild of the store (`t2r library rebuild`)")
