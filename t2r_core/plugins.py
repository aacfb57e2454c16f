"""Plugin discovery and the registry of everything plugins contribute.

Plugins are found through the entry-point group ``text2reward`` — the core's
own built-ins too. ``T2R_LOAD_PLUGINS`` (a comma list of entry-point or
distribution names; the empty string loads none) restricts what loads. A
plugin that fails to import, or raises in a hook, is recorded with its error
and everything else keeps working.
"""

from __future__ import annotations

import importlib
import os
import threading
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from typing import Any

import pluggy

from t2r_core import hookspecs
from t2r_core.errors import DuplicateNameError, UnknownNameError
from t2r_core.protocols import EnvAbstraction, TaskSpec

__all__ = [
    "ENTRY_POINT_GROUP",
    "PluginInfo",
    "Registration",
    "Registry",
    "get_registry",
    "reset_registry",
]

ENTRY_POINT_GROUP = "text2reward"
KINDS = ("envs", "tasks", "llm_backends", "retrievers", "trainers", "commands")
_HOOK_KIND = {
    "register_envs": "envs",
    "register_llm_backends": "llm_backends",
    "register_retrievers": "retrievers",
    "register_trainers": "trainers",
}


@dataclass
class PluginInfo:
    """What ``t2r plugins list`` shows for one plugin."""

    name: str
    distribution: str
    version: str
    module: str = ""
    hooks: list[str] = field(default_factory=list)
    registers: dict[str, list[str]] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        return "ok" if not self.errors else "error: " + "; ".join(self.errors)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "distribution": self.distribution,
            "version": self.version,
            "hooks": list(self.hooks),
            "registers": {k: list(v) for k, v in self.registers.items() if v},
            "status": self.status,
        }


@dataclass
class Registration:
    """A named factory (LLM backend, retriever or trainer) and who registered it."""

    name: str
    factory: Callable[..., Any]
    plugin: str
    distribution: str
    description: str = ""
    matches: Callable[[str], bool] | None = None


class Registry:
    """Everything the loaded plugins registered, by kind and name."""

    def __init__(self, allow: Iterable[str] | None = None, *, extra_plugins: Iterable[tuple[str, object]] = ()) -> None:
        self.pm = pluggy.PluginManager("text2reward")
        self.pm.add_hookspecs(hookspecs)
        self.plugins: dict[str, PluginInfo] = {}
        self.envs: dict[str, EnvAbstraction] = {}
        self.tasks: dict[str, tuple[TaskSpec, EnvAbstraction]] = {}
        self.llm_backends: dict[str, Registration] = {}
        self.retrievers: dict[str, Registration] = {}
        self.trainers: dict[str, Registration] = {}
        self._owner: dict[tuple[str, str], PluginInfo] = {}
        self._conflicts: dict[tuple[str, str], str] = {}
        self._allow = None if allow is None else {a.strip() for a in allow if a.strip()}
        self._load_entry_points()
        for name, module in extra_plugins:
            self._add_plugin(name, module, PluginInfo(name=name, distribution="(in-process)", version=""))
        self._collect()

    # ------------------------------------------------------------------ loading
    def _allowed(self, ep: EntryPoint) -> bool:
        if self._allow is None:
            return True
        dist = ep.dist.name if ep.dist is not None else ""
        return ep.name in self._allow or dist in self._allow

    def _load_entry_points(self) -> None:
        seen: set[str] = set()
        for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            if ep.name in seen or not self._allowed(ep):
                continue
            seen.add(ep.name)
            dist = ep.dist.name if ep.dist is not None else "(unknown)"
            version = ep.dist.version if ep.dist is not None else ""
            info = PluginInfo(name=ep.name, distribution=dist, version=version, module=ep.value)
            try:
                module = ep.load()
            except Exception as exc:  # a broken plugin must not break the others
                info.errors.append(f"failed to import {ep.value!r}: {type(exc).__name__}: {exc}")
                info.registers = {}
                self.plugins[ep.name] = info
                continue
            self._add_plugin(ep.name, module, info)

    def _add_plugin(self, name: str, module: object, info: PluginInfo) -> None:
        try:
            self.pm.register(module, name=name)
        except Exception as exc:
            info.errors.append(f"could not register: {type(exc).__name__}: {exc}")
        else:
            info.hooks = sorted(h.name for h in self.pm.get_hookcallers(module) or [])
        info.registers = {k: [] for k in KINDS}
        self.plugins[name] = info

    def _impls(self, hook_name: str):
        hook = getattr(self.pm.hook, hook_name)
        return hook.get_hookimpls()

    def _collect(self) -> None:
        for hook_name, kind in _HOOK_KIND.items():
            for impl in self._impls(hook_name):
                info = self.plugins[impl.plugin_name]
                register = self._register_callback(kind, info)
                try:
                    impl.function(register=register)
                except Exception as exc:
                    tb = traceback.extract_tb(exc.__traceback__)[-1]
                    info.errors.append(
                        f"{hook_name} raised {type(exc).__name__}: {exc} ({os.path.basename(tb.filename)}:{tb.lineno})"
                    )

    def _claim(self, kind: str, name: str, info: PluginInfo) -> bool:
        key = (kind, name)
        owner = self._owner.get(key)
        if owner is not None and owner is not info:
            msg = (
                f"{kind[:-1].replace('_', ' ')} {name!r} is registered by both "
                f"{owner.distribution} (plugin {owner.name!r}) and {info.distribution} (plugin {info.name!r})"
            )
            self._conflicts[key] = msg
            info.errors.append(msg)
            return False
        self._owner[key] = info
        return True

    def _register_callback(self, kind: str, info: PluginInfo) -> Callable[..., None]:
        if kind == "envs":

            def register_env(abstraction: EnvAbstraction) -> None:
                family = getattr(abstraction, "family", None)
                if not isinstance(family, str) or not family:
                    raise TypeError("register(abstraction): the abstraction needs a non-empty str 'family'")
                if not self._claim("envs", family, info):
                    return
                self.envs[family] = abstraction
                info.registers["envs"].append(family)
                for task in abstraction.tasks():
                    if not task.id.startswith(family + "/"):
                        raise ValueError(f"task id {task.id!r} must start with its family {family + '/'!r}")
                    if self._claim("tasks", task.id, info):
                        self.tasks[task.id] = (task, abstraction)
                        info.registers["tasks"].append(task.id)

            return register_env

        table: dict[str, Registration] = getattr(self, kind)

        def register(
            name: str,
            factory: Callable[..., Any],
            *,
            description: str = "",
            matches: Callable[[str], bool] | None = None,
        ) -> None:
            if not isinstance(name, str) or not name:
                raise TypeError("register(name, factory): name must be a non-empty str")
            if not callable(factory):
                raise TypeError(f"register({name!r}, factory): factory must be callable")
            if not self._claim(kind, name, info):
                return
            table[name] = Registration(name, factory, info.name, info.distribution, description, matches)
            info.registers[kind].append(name)

        return register

    # ------------------------------------------------------------------ lookup
    def _check_conflict(self, kind: str, name: str) -> None:
        msg = self._conflicts.get((kind, name))
        if msg:
            raise DuplicateNameError(msg + "; uninstall one of them or restrict T2R_LOAD_PLUGINS")

    def task(self, task_id: str) -> tuple[TaskSpec, EnvAbstraction]:
        """The task spec and its family's abstraction."""
        self._check_conflict("tasks", task_id)
        try:
            return self.tasks[task_id]
        except KeyError:
            raise UnknownNameError("task", task_id, self.tasks) from None

    def env(self, family: str) -> EnvAbstraction:
        self._check_conflict("envs", family)
        try:
            return self.envs[family]
        except KeyError:
            raise UnknownNameError("environment family", family, self.envs) from None

    def trainer(self, name: str) -> Registration:
        self._check_conflict("trainers", name)
        try:
            return self.trainers[name]
        except KeyError:
            raise UnknownNameError("trainer", name, self.trainers) from None

    def retriever(self, name: str) -> Registration:
        self._check_conflict("retrievers", name)
        try:
            return self.retrievers[name]
        except KeyError:
            raise UnknownNameError("retriever", name, self.retrievers) from None

    def llm_backend(self, model: str) -> Registration:
        """The backend for ``model``: an exact name first, then the first that claims it."""
        self._check_conflict("llm_backends", model)
        if model in self.llm_backends:
            return self.llm_backends[model]
        for reg in self.llm_backends.values():
            if reg.matches is not None:
                try:
                    if reg.matches(model):
                        return reg
                except Exception:
                    continue
        raise UnknownNameError("LLM backend or model", model, self.llm_backends)

    def list_tasks(self, family: str | None = None) -> list[TaskSpec]:
        if family is not None and family not in self.envs:
            raise UnknownNameError("environment family", family, self.envs)
        return [t for t, _ in self.tasks.values() if family is None or t.family == family]

    def register_commands(self, cli: Any) -> None:
        """Let plugins add CLI commands; a failing plugin is recorded, not fatal."""
        for impl in self._impls("register_commands"):
            info = self.plugins[impl.plugin_name]
            before = set(getattr(cli, "commands", {}))
            try:
                impl.function(cli=cli)
            except Exception as exc:
                info.errors.append(f"register_commands raised {type(exc).__name__}: {exc}")
            info.registers.setdefault("commands", []).extend(sorted(set(getattr(cli, "commands", {})) - before))

    def plugin_list(self) -> list[PluginInfo]:
        return [self.plugins[k] for k in sorted(self.plugins)]


_registry: Registry | None = None
_lock = threading.Lock()


def _allow_from_env() -> list[str] | None:
    raw = os.environ.get("T2R_LOAD_PLUGINS")
    if raw is None:
        return None
    return [p for p in raw.split(",") if p.strip()]


def get_registry() -> Registry:
    """The process-wide registry, loaded on first use."""
    global _registry
    with _lock:
        if _registry is None:
            _registry = Registry(_allow_from_env())
        return _registry


def reset_registry() -> None:
    """Forget the loaded plugins (tests; after installing a plugin in-process)."""
    global _registry
    with _lock:
        _registry = None
    importlib.invalidate_caches()
