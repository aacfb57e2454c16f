"""Entry point ``t2r_litellm``: registers the ``litellm`` LLM backend.

Light on purpose: only :mod:`t2r_litellm.routes` (string logic) is imported
here; the backend module and litellm load when a backend is built and used.
"""

from __future__ import annotations

from typing import Any

from t2r_core import hookimpl
from t2r_litellm.routes import claims

DESCRIPTION = (
    "any litellm model string: gpt-4, ollama/codellama, ollama_chat/..., hosted_vllm/..., "
    "huggingface/... (TGI), openai/<model> with llm.api_base; aliases llama-2-7b-chat, codellama-34b-instruct"
)


def factory(config: Any) -> Any:
    """Build a :class:`~t2r_litellm.backend.LiteLLMBackend` for ``config`` (an LLMConfig)."""
    from t2r_litellm.backend import LiteLLMBackend

    return LiteLLMBackend(config)


@hookimpl
def register_llm_backends(register: Any) -> None:
    register("litellm", factory, matches=claims, description=DESCRIPTION)
