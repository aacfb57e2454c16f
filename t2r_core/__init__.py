"""text2reward core: protocols, plugin registry, config, generation, training pipeline, CLI.

The programmatic API::

    import t2r_core as t2r
    t2r.list_plugins()               # [PluginInfo, ...]
    t2r.get_task("mujoco/hopper-move-forward")  # (TaskSpec, EnvAbstraction)
    t2r.list_tasks(family="mujoco")
    t2r.load_config()                # Config

Nothing here imports a simulator, torch or a network client.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from t2r_core.config import Config, load_config
from t2r_core.errors import ConfigError, T2RError, UnknownNameError
from t2r_core.hookspecs import hookimpl
from t2r_core.plugins import get_registry, reset_registry
from t2r_core.protocols import (
    EnvAbstraction,
    LLMBackend,
    Retriever,
    RewardCandidate,
    RewardExample,
    TaskSpec,
    Trainer,
    TrainResult,
    ValidationReport,
)

if TYPE_CHECKING:
    from t2r_core.plugins import PluginInfo

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "hookimpl",
    "Config",
    "load_config",
    "T2RError",
    "ConfigError",
    "UnknownNameError",
    "EnvAbstraction",
    "LLMBackend",
    "Retriever",
    "Trainer",
    "TaskSpec",
    "RewardExample",
    "RewardCandidate",
    "ValidationReport",
    "TrainResult",
    "get_registry",
    "reset_registry",
    "list_plugins",
    "get_task",
    "list_tasks",
]


def list_plugins() -> list[PluginInfo]:
    """Every discovered plugin with its hooks, registered names and status."""
    return get_registry().plugin_list()


def get_task(task_id: str) -> tuple[TaskSpec, EnvAbstraction]:
    """The task spec and its family's abstraction; UnknownNameError with suggestions otherwise."""
    return get_registry().task(task_id)


def list_tasks(family: str | None = None) -> list[TaskSpec]:
    """All registered tasks, optionally of one family."""
    return get_registry().list_tasks(family)


def __getattr__(name: str) -> Any:  # lazily expose the heavier pipeline API
    if name == "Text2Reward":
        from t2r_core.api import Text2Reward

        return Text2Reward
    raise AttributeError(name)
