"""text2reward LLM backend for any litellm model string.

Importing this package imports nothing of litellm; the backend imports it on
its first ``complete()`` call. See :mod:`t2r_litellm.backend`.
"""

from __future__ import annotations

from t2r_litellm.routes import DEFAULT_ALIASES, claims, resolve

__all__ = ["DEFAULT_ALIASES", "claims", "resolve", "__version__"]

__version__ = "0.1.0"
