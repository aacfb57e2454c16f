"""Model strings: which ones this backend claims, aliases, providers and their API-key env vars.

Pure string logic; imports nothing of litellm, so ``t2r plugins list`` and the
registry's ``matches`` checks stay instant.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "DEFAULT_ALIASES",
    "PROVIDERS",
    "Route",
    "claims",
    "provider_of",
    "resolve",
]

# Short names for the paper's three models. Override or extend them with
# ``[llm.aliases]`` in t2r.toml (``T2R_LLM__ALIASES='{"gpt-4": "gpt-4-0314"}'``).
#
# - The paper used ``gpt-4-0314``; OpenAI has deprecated that snapshot, so the
#   alias points at the current ``gpt-4`` and you pin the snapshot with an alias
#   override when your account still serves it.
# - The two Llama models default to a local Ollama server (``ollama_chat``
#   uses Ollama's /api/chat, which applies the model's chat template).
DEFAULT_ALIASES: dict[str, str] = {
    "gpt-4": "gpt-4",
    "gpt4": "gpt-4",
    "llama-2-7b-chat": "ollama_chat/llama2:7b-chat",
    "codellama-34b-instruct": "ollama_chat/codellama:34b-instruct",
    "code-llama-34b-instruct": "ollama_chat/codellama:34b-instruct",
}

# litellm provider prefixes we claim (``<provider>/<model>``). A subset of
# ``litellm.provider_list`` written out so that no litellm import is needed.
PROVIDERS: frozenset[str] = frozenset(
    {
        "openai",
        "text-completion-openai",
        "azure",
        "azure_ai",
        "anthropic",
        "ollama",
        "ollama_chat",
        "hosted_vllm",
        "vllm",
        "huggingface",
        "openrouter",
        "together_ai",
        "groq",
        "mistral",
        "codestral",
        "deepseek",
        "gemini",
        "vertex_ai",
        "bedrock",
        "cohere",
        "cohere_chat",
        "replicate",
        "fireworks_ai",
        "perplexity",
        "deepinfra",
        "anyscale",
        "lm_studio",
        "llamafile",
        "xai",
        "databricks",
        "sagemaker",
        "watsonx",
        "nvidia_nim",
        "cerebras",
        "litellm_proxy",
        "custom_openai",
        "github",
        "sambanova",
    }
)

# Bare model names litellm routes by itself (OpenAI, Anthropic, Google, ...).
_BARE = re.compile(
    r"^(gpt-4|gpt-3\.5|gpt-4o|gpt-4\.1|gpt-5|chatgpt-|o1|o3|o4|claude-|gemini-|command-r|mistral-(large|medium|small))",
    re.IGNORECASE,
)

# Providers that take an OpenAI-style ``n`` (several choices in one request).
# Every other provider gets ``n`` separate requests.
N_NATIVE: frozenset[str] = frozenset(
    {"openai", "text-completion-openai", "azure", "hosted_vllm", "vllm", "custom_openai", "litellm_proxy", "deepinfra",
     "together_ai", "fireworks_ai", "lm_studio", "llamafile"}
)

# The env var litellm reads a provider's key from (what the error message tells you to set).
KEY_ENV: dict[str, str] = {
    "openai": "OPENAI_API_KEY",
    "text-completion-openai": "OPENAI_API_KEY",
    "azure": "AZURE_API_KEY",
    "anthropic": "ANTHROPIC_API_KEY",
    "huggingface": "HUGGINGFACE_API_KEY",
    "hosted_vllm": "HOSTED_VLLM_API_KEY",
    "openrouter": "OPENROUTER_API_KEY",
    "together_ai": "TOGETHERAI_API_KEY",
    "groq": "GROQ_API_KEY",
    "mistral": "MISTRAL_API_KEY",
    "deepseek": "DEEPSEEK_API_KEY",
    "gemini": "GEMINI_API_KEY",
    "cohere": "COHERE_API_KEY",
    "cohere_chat": "COHERE_API_KEY",
    "replicate": "REPLICATE_API_KEY",
    "fireworks_ai": "FIREWORKS_AI_API_KEY",
    "perplexity": "PERPLEXITYAI_API_KEY",
    "deepinfra": "DEEPINFRA_API_KEY",
    "xai": "XAI_API_KEY",
    "cerebras": "CEREBRAS_API_KEY",
    "litellm_proxy": "LITELLM_PROXY_API_KEY",
}

# Other env vars that also configure a provider's credentials. HF_TOKEN is passed
# on as the key; the others are read by litellm itself.
ALT_KEY_ENV: dict[str, tuple[str, ...]] = {
    "anthropic": ("ANTHROPIC_AUTH_TOKEN",),
    "huggingface": ("HF_TOKEN",),
    "azure": ("AZURE_OPENAI_API_KEY", "AZURE_AD_TOKEN"),
}

# Providers that run locally and need no key.
KEYLESS: frozenset[str] = frozenset({"ollama", "ollama_chat", "vllm", "lm_studio", "llamafile"})

# Where a provider listens when no api_base is given (for error messages only).
DEFAULT_BASE: dict[str, str] = {
    "openai": "https://api.openai.com/v1",
    "anthropic": "https://api.anthropic.com",
    "ollama": "http://localhost:11434",
    "ollama_chat": "http://localhost:11434",
    "huggingface": "https://api-inference.huggingface.co",
}


def provider_of(route: str) -> str:
    """The litellm provider of a route: its prefix, or the vendor of a bare model name."""
    head, sep, _ = route.partition("/")
    if sep and head.lower() in PROVIDERS:
        return head.lower()
    low = route.lower()
    if low.startswith("claude-"):
        return "anthropic"
    if low.startswith(("gemini-",)):
        return "gemini"
    if low.startswith("command-r"):
        return "cohere_chat"
    if low.startswith("mistral-"):
        return "mistral"
    return "openai"


def _is_route(model: str) -> bool:
    head, sep, rest = model.partition("/")
    if sep:
        return head.lower() in PROVIDERS and bool(rest)
    return bool(_BARE.match(model))


def claims(model: str, aliases: Mapping[str, str] | None = None) -> bool:
    """True for litellm model strings and for aliases (built-in ones and ``aliases``).

    The registry calls this as ``matches(model)``; core built-ins (``library``,
    ``replay``) are matched by exact name before any ``matches`` runs.
    """
    if not model or not isinstance(model, str):
        return False
    if model in DEFAULT_ALIASES or (aliases and model in aliases):
        return True
    if _is_route(model):
        return True
    if aliases is None:
        return model in _config_aliases()
    return False


def _config_aliases() -> dict[str, str]:
    """Aliases from the effective configuration (t2r.toml / T2R_LLM__ALIASES), best effort."""
    try:
        from t2r_core.config import load_config

        return dict(load_config().llm.aliases)
    except Exception:
        return {}


@dataclass(frozen=True)
class Route:
    """A resolved model: what the user asked for and the litellm model string it becomes."""

    requested: str
    model: str  # the litellm model string
    provider: str

    @property
    def is_alias(self) -> bool:
        return self.requested != self.model

    @property
    def call_model(self) -> str:
        """The string handed to ``litellm.completion``: bare names get their provider prefix.

        litellm infers the provider of a bare name from its price table only, and
        retired snapshots such as ``gpt-4-0314`` are no longer in it.
        """
        head, sep, _ = self.model.partition("/")
        if sep and head.lower() in PROVIDERS:
            return self.model
        return f"{self.provider}/{self.model}"


def resolve(model: str, aliases: Mapping[str, str] | None = None) -> Route:
    """Resolve aliases (config first, then built-in; chains of aliases are followed)."""
    table = {**DEFAULT_ALIASES, **(aliases or {})}
    seen: set[str] = set()
    current = model
    while current in table and current not in seen:
        seen.add(current)
        nxt = table[current]
        if nxt == current:
            break
        current = nxt
    return Route(requested=model, model=current, provider=provider_of(current))
