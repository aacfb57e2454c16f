"""Hook specifications: the plugin author's reference.

A plugin is a module registered under the entry-point group ``text2reward``::

    [project.entry-points.text2reward]
    my_plugin = "my_package.plugin"

and implements any of the hooks below with :data:`t2r_core.hookimpl`. Each
``register_*`` hook receives a ``register`` callback; call it once per thing
the plugin contributes. Keep the module light: import simulators, torch or
network clients inside the objects' methods, never at module import, so that
``t2r plugins list`` stays fast.
"""

from __future__ import annotations

from typing import Any

import pluggy

hookspec = pluggy.HookspecMarker("text2reward")
hookimpl = pluggy.HookimplMarker("text2reward")


@hookspec
def register_envs(register: Any) -> None:
    """Register environment families: call ``register(abstraction)`` with an EnvAbstraction."""


@hookspec
def register_llm_backends(register: Any) -> None:
    """Register LLM backends: ``register(name, factory, *, matches=None, description="")``; factory(LLMConfig) -> LLMBackend, matches(model) claims model strings."""


@hookspec
def register_retrievers(register: Any) -> None:
    """Register retrievers: ``register(name, factory, *, description="")``; factory(RetrieverConfig) -> Retriever."""


@hookspec
def register_trainers(register: Any) -> None:
    """Register trainers: ``register(name, factory, *, description="")``; factory() -> Trainer."""


@hookspec
def register_commands(cli: Any) -> None:
    """Add CLI commands: ``cli`` is the root click group of ``t2r``; use ``@cli.command()``."""
