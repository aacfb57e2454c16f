"""The ``t2r`` command line.

Each area of commands lives in its own module of this package, listed in
``AREAS``; each module has ``register(cli)``. Plugins add commands through the
``register_commands`` hook. Command modules import heavy things inside the
command functions only, so ``t2r --help`` and ``t2r plugins list`` stay fast.
"""

from __future__ import annotations

import importlib
import json
import sys
from collections.abc import Callable
from typing import Any

import click

from t2r_core import __version__
from t2r_core.errors import T2RError

AREAS = [
    "t2r_core.cli.core_cmds",
    "t2r_core.cli.library",
    "t2r_core.cli.training",
    "t2r_core.cli.generation",
    "t2r_core.cli.feedback",
]


class State:
    """Per-invocation state: the config path and CLI overrides."""

    def __init__(self, config_path: str | None) -> None:
        self.config_path = config_path

    def config(self, overrides: dict[str, Any] | None = None):
        from t2r_core.config import load_config

        return load_config(self.config_path, overrides=overrides)


class T2RGroup(click.Group):
    """A click group that turns :class:`T2RError` into a message and its exit code."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except T2RError as exc:
            if ctx.meta.get("t2r_json"):
                click.echo(json.dumps(exc.to_dict()), err=False)
            click.secho(f"Error: {exc.message}", fg="red", err=True)
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.secho("Interrupted; what finished is kept (see `t2r run --resume`).", fg="yellow", err=True)
            ctx.exit(130)


@click.group(cls=T2RGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="t2r")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None, help="config file (default ./t2r.toml)")
@click.pass_context
def cli(ctx: click.Context, config_path: str | None) -> None:
    """text2reward: dense reward code from plain-language goals, trained and refined."""
    ctx.obj = State(config_path)


def json_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--json``: print machine-readable output (and errors as JSON objects)."""

    def cb(ctx: click.Context, _p: click.Parameter, value: bool) -> bool:
        if value:
            ctx.meta["t2r_json"] = True
        return value

    return click.option("--json", "as_json", is_flag=True, callback=cb, expose_value=True, help="print JSON")(f)


def parse_sets(items: tuple[str, ...] | list[str]) -> dict[str, Any]:
    """``--set llm.model=gpt-4 --set trainer.seeds=[0,1]`` -> nested overrides (values parsed as JSON if they parse)."""
    from t2r_core.config import _parse_env_value
    from t2r_core.errors import ConfigError

    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set llm.model=gpt-4")
        node = out
        parts = key.strip().split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = _parse_env_value(raw)
    return out


def set_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--set KEY=VALUE`` (repeatable): override any config key from the command line."""
    return click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="override a config key")(f)


def _build() -> click.Group:
    for area in AREAS:
        importlib.import_module(area).register(cli)
    from t2r_core.plugins import get_registry

    get_registry().register_commands(cli)
    return cli


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    group = _build()
    group.main(args=argv if argv is not None else sys.argv[1:], prog_name="t2r")
