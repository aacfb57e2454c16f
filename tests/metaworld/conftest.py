"""Shared MetaWorld fixtures: one env per task for the whole session (creation takes ~0.7 s)."""

from __future__ import annotations

import warnings

import pytest

pytest.importorskip("metaworld")



@pytest.fixture(scope="session")
def abstraction():
    from t2r_metaworld import MetaWorldAbstraction

    return MetaWorldAbstraction()


@pytest.fixture(scope="session")
def task_by_name(abstraction):
    return {t.name: t for t in abstraction.tasks()}


class _EnvCache:
    """One (env, view) per task, made once by the real adapter."""

    def __init__(self, abstraction) -> None:
        self.abstraction = abstraction
        self._envs: dict[str, tuple] = {}

    def get(self, name: str):
        if name not in self._envs:
            task = next(t for t in self.abstraction.tasks() if t.name == name)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                env = self.abstraction.make_env(task, seed=0)
            env.reset(seed=0)
            self._envs[name] = (task, env, self.abstraction.view(env))
        return self._envs[name]

    def close(self) -> None:
        for _, env, _ in self._envs.values():
            env.close()


@pytest.fixture(scope="session")
def envs(abstraction):
    cache = _EnvCache(abstraction)
    yield cache
    cache.close()
