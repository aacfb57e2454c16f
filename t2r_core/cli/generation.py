"""``t2r prompt``, ``t2r generate``, ``t2r validate``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from t2r_core.cli import json_option


def register(cli: click.Group) -> None:
    @cli.command("prompt")
    @click.argument("task")
    @click.option("--instruction", default=None, help="instruction (default: the task's own)")
    @click.option("--few-shot", "few_shot", type=int, default=None, help="few-shot examples (default: retriever.k)")
    @json_option
    @click.pass_obj
    def prompt_cmd(state, task: str, instruction: str | None, few_shot: int | None, as_json: bool) -> None:
        """Print the exact prompt sent to the LLM for TASK."""
        from t2r_core.generation import build_prompt, render_prompt

        cfg = state.config()
        messages = build_prompt(task, config=cfg, instruction=instruction, few_shot=few_shot)
        if as_json:
            click.echo(json.dumps(messages, indent=2))
        else:
            click.echo(render_prompt(messages), nl=False)

    @cli.command("generate")
    @click.argument("task")
    @click.option("--instruction", default=None, help="instruction (default: the task's own)")
    @click.option("--llm", "llm", default=None, help="backend name or model string (default: llm.model = library)")
    @click.option("--few-shot", "few_shot", type=int, default=None, help="few-shot examples (default: retriever.k)")
    @click.option("--out", "out", type=click.Path(file_okay=False), default=None, help="write prompt, replies, reward")
    @click.option("--record", "record", type=click.Path(dir_okay=False), default=None,
                  help="also write a session file the replay backend plays back (llm.record)")
    @json_option
    @click.pass_obj
    def generate_cmd(
        state, task: str, instruction: str | None, llm: str | None, few_shot: int | None, out: str | None, as_json: bool,
        record: str | None = None,
    ) -> None:
        """Generate a reward for TASK: prompt, LLM, validation, repair rounds."""
        from t2r_core.generation import generate
        from t2r_core.sandbox import shutdown_workers

        cfg = state.config({"llm": {"model": llm, "record": record}})
        log = None if as_json else (lambda m: click.echo(m, err=True))
        try:
            result = generate(task, config=cfg, instruction=instruction, few_shot=few_shot, out_dir=out, log=log)
        finally:
            shutdown_workers()
        if as_json:
            d = result.to_dict()
            d["out"] = out
            click.echo(json.dumps(d, indent=2, default=str))
        else:
            if result.note:
                click.secho(f"Note: {result.note}", fg="yellow")
            if result.valid and result.candidate is not None:
                click.echo(result.candidate.code, nl=False)
                click.secho(
                    f"# valid after {len(result.rounds)} repl{'y' if len(result.rounds) == 1 else 'ies'} "
                    f"({result.backend})",
                    fg="green",
                    err=True,
                )
            else:
                click.secho(
                    f"no valid reward after {len(result.rounds)} replies: [{result.report.error_type}] "
                    f"{result.report.message}",
                    fg="red",
                    err=True,
                )
            if out:
                click.echo(
                    f"wrote {Path(out)}/{{prompt.md,reply.md,reward.py,validation.json,transcript.jsonl}}", err=True
                )
        if not result.valid:
            sys.exit(1)

    @cli.command("validate")
    @click.argument("task")
    @click.argument("file", type=click.Path(exists=True, dir_okay=False))
    @json_option
    @click.pass_obj
    def validate_cmd(state, task: str, file: str, as_json: bool) -> None:
        """Validate reward code in FILE for TASK (exit 0 when valid, 1 otherwise)."""
        from t2r_core.errors import RewardCodeError
        from t2r_core.extract import extract_code
        from t2r_core.generation import validate
        from t2r_core.protocols import ValidationReport
        from t2r_core.sandbox import shutdown_workers

        cfg = state.config()
        text = Path(file).read_text()
        try:
            code = text if file.endswith(".py") else extract_code(text)
            try:
                report = validate(code, task, config=cfg)
            finally:
                shutdown_workers()
        except RewardCodeError as exc:
            report = ValidationReport(False, exc.error_type, exc.reason, {})
        if as_json:
            click.echo(json.dumps(report.to_dict(), indent=2, default=str))
        elif report.valid:
            d = report.details
            click.secho(
                f"valid: {d.get('n_states')} states, reward in [{d.get('reward_min'):.4g}, {d.get('reward_max'):.4g}], "
                f"{d.get('call_ms_max', 0):.3f} ms per call at most",
                fg="green",
            )
        else:
            click.secho(f"invalid [{report.error_type}]: {report.message}", fg="red")
            tb = report.details.get("traceback")
            if tb:
                click.echo(tb)
        sys.exit(0 if report.valid else 1)
