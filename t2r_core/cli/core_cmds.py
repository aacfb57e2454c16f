"""``t2r plugins list``, ``t2r tasks list``, ``t2r config show``."""

from __future__ import annotations

import json

import click

from t2r_core.cli import json_option, parse_sets, set_option


def _table(title: str, columns: list[str], rows: list[list[str]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_lines=False)
    for c in columns:
        table.add_column(c, overflow="fold")
    for r in rows:
        table.add_row(*r)
    Console(soft_wrap=False).print(table)


def register(cli: click.Group) -> None:
    @cli.group("plugins")
    def plugins() -> None:
        """Installed plugins."""

    @plugins.command("list")
    @json_option
    def plugins_list(as_json: bool) -> None:
        """Every plugin: distribution, hooks, what it registers, status."""
        from t2r_core import list_plugins

        infos = list_plugins()
        if as_json:
            click.echo(json.dumps([p.to_dict() for p in infos], indent=2))
            return
        rows = []
        for p in infos:
            regs = "; ".join(
                f"{k}: {len(v)}" if k == "tasks" and len(v) > 3 else f"{k}: {', '.join(v)}"
                for k, v in p.to_dict()["registers"].items()
            )
            rows.append([p.name, f"{p.distribution} {p.version}", ", ".join(p.hooks), regs, p.status])
        _table("text2reward plugins", ["name", "distribution", "hooks", "registers", "status"], rows)

    @cli.group("tasks")
    def tasks() -> None:
        """Registered tasks."""

    @tasks.command("list")
    @click.option("--family", default=None, help="only this environment family")
    @json_option
    def tasks_list(family: str | None, as_json: bool) -> None:
        """Every task: id, family, instruction, success criterion, oracle."""
        from t2r_core import list_tasks

        items = list_tasks(family)
        if as_json:
            out = [
                {
                    "id": t.id,
                    "family": t.family,
                    "instruction": t.instruction,
                    "success": t.success,
                    "has_oracle": t.has_oracle,
                }
                for t in items
            ]
            click.echo(json.dumps(out, indent=2))
            return
        rows = [[t.id, t.instruction, t.success, "yes" if t.has_oracle else "no"] for t in items]
        _table("tasks", ["id", "instruction", "success", "oracle"], rows)

    @cli.group("config")
    def config() -> None:
        """Configuration."""

    @config.command("show")
    @click.option("--llm", default=None, help="override llm.model")
    @set_option
    @json_option
    @click.pass_obj
    def config_show(state, llm: str | None, sets: tuple[str, ...], as_json: bool) -> None:
        """The effective configuration (file < T2R_* env vars < flags)."""
        overrides = parse_sets(sets)
        if llm:
            overrides.setdefault("llm", {})["model"] = llm
        cfg = state.config(overrides)
        if as_json:
            click.echo(json.dumps(cfg.to_dict(), indent=2))
            return
        click.echo(_to_toml(cfg.to_dict()))


def _toml_value(v) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v)


def _to_toml(d: dict) -> str:
    """Render the config as TOML (unset keys as comments)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for section, body in d.items():
        if not isinstance(body, dict):
            continue
        lines += ["", f"[{section}]"]
        for k, v in body.items():
            lines.append(f"# {k} = (unset)" if v is None else f"{k} = {_toml_value(v)}")
    return "\n".join(lines)
