"""The core's own plugins, registered through the ``text2reward`` entry point like any other."""

from __future__ import annotations

from t2r_core.hookspecs import hookimpl


@hookimpl
def register_retrievers(register):
    def lexical(config):
        from t2r_core.pool import LexicalRetriever

        return LexicalRetriever(config.path if config is not None else None)

    register("lexical", lexical, description="TF-IDF over instructions; no dependencies")
