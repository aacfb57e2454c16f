"""Every hook spec is documented in docs/plugins.md with its signature (datasette's rule)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

from t2r_core import hookspecs

DOC = Path(__file__).resolve().parents[2] / "docs" / "plugins.md"


def hook_specs():
    return {
        name: fn
        for name, fn in vars(hookspecs).items()
        if callable(fn) and hasattr(fn, "text2reward_spec")
    }


def test_there_are_hook_specs():
    assert set(hook_specs()) == {
        "register_envs",
        "register_llm_backends",
        "register_retrievers",
        "register_trainers",
        "register_commands",
    }


def test_every_hook_is_documented_with_its_signature():
    documented = dict(re.findall(r"^### `(\w+)\(([^)]*)\)`", DOC.read_text(), flags=re.M))
    for name, fn in hook_specs().items():
        assert name in documented, f"hook {name} is missing from docs/plugins.md"
        params = ", ".join(inspect.signature(fn).parameters)
        assert documented[name] == params, f"docs/plugins.md documents {name}({documented[name]}), spec is ({params})"
    assert set(documented) <= set(hook_specs()), "docs/plugins.md documents hooks that do not exist"


def test_every_hook_has_a_docstring():
    for name, fn in hook_specs().items():
        assert (fn.__doc__ or "").strip(), f"hook spec {name} has no docstring"
