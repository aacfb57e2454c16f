"""Fixtures of the generation tests: the in-process ``toy`` family, a config, the shared sandbox worker."""

from __future__ import annotations

import gen_toyenv
import pytest


@pytest.fixture(scope="module")
def toy_registry():
    """A registry with the installed plugins plus the in-process ``toy`` family (also seen by the sandbox worker).

    Module-scoped, and restored afterwards, so that other test areas never see the toy family.
    """
    from t2r_core import plugins
    from t2r_core.sandbox import shutdown_workers

    old = plugins._registry
    plugins._registry = plugins.Registry(plugins._allow_from_env(), extra_plugins=[("gen_toy", gen_toyenv)])
    yield plugins._registry
    shutdown_workers()
    plugins._registry = old


@pytest.fixture
def cfg(tmp_path, toy_registry):
    """A config independent of the user's files and env vars: lexical retriever in a temp dir."""
    from t2r_core.config import load_config

    return load_config(
        environ={},
        cwd=tmp_path,
        overrides={"retriever": {"name": "lexical", "path": str(tmp_path / "pool")}, "validation": {"n_states": 8}},
    )


@pytest.fixture
def toy():
    return gen_toyenv
