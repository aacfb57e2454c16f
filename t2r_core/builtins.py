"""The core's own plugins, registered through the ``text2reward`` entry point like any other."""

from __future__ import annotations

from t2r_core.hookspecs import hookimpl


@hookimpl
def register_retrievers(register):
    def lexical(config):
        from t2r_core.pool import LexicalRetriever

        return LexicalRetriever(config.path if config is not None else None)

    register("lexical", lexical, description="TF-IDF over instructions; no dependencies")


@hookimpl
def register_llm_backends(register):
    def library(config):
        from t2r_core.generation_backends import LibraryBackend

        return LibraryBackend(config)

    def replay(config):
        from t2r_core.generation_backends import ReplayBackend

        return ReplayBackend(config)

    register(
        "library",
        library,
        description="offline default: reuses the best-matching verified reward of the pool (says so; no LLM is asked)",
    )
    register("replay", replay, description="plays back a recorded session file (llm.replay)")
