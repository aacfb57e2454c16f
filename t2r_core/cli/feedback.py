"""``t2r feedback`` and the refinement options of ``t2r run`` (``--interactive``, ``--auto-feedback``, ``--candidates``).

Heavy imports happen inside the commands.
"""

from __future__ import annotations

import json
from typing import Any

import click

from t2r_core.cli import json_option, parse_sets, set_option


def refine_options(f):
    """The options ``t2r run`` takes for refinement (see :func:`run_refined`)."""
    f = click.option("--candidates", type=click.IntRange(min=1), default=1, show_default=True,
                     help="rewards generated per iteration; each is trained, the best by task success is kept")(f)
    f = click.option("--auto-feedback", type=click.IntRange(min=0), default=0, metavar="N",
                     help="N further iterations with automatic feedback (success curve and per-term statistics)")(f)
    f = click.option("--interactive", is_flag=True,
                     help="after each iteration show the outcome and ask for a description and feedback "
                          "(an empty feedback ends)")(f)
    return f


def wants_refinement(refine: dict[str, Any]) -> bool:
    return bool(refine.get("interactive") or refine.get("auto_feedback") or int(refine.get("candidates") or 1) > 1)


def _show(res: Any, *, err: bool = False) -> None:
    from t2r_core.feedback import iteration_lines

    for line in iteration_lines(res):
        click.echo(line, err=err)


def _ask(res: Any, err: bool = False) -> Any:
    """The two questions of the interactive loop (on stderr with --json); None at the end of input."""
    from t2r_core.feedback import Asked

    try:
        description = click.prompt("What did you see? (description; empty: none)", default="", show_default=False,
                                   err=err)
        text = click.prompt("Feedback for the next reward (empty: stop)", default="", show_default=False, err=err)
    except click.exceptions.Abort:  # end of input
        click.echo("")
        return None
    return Asked(text=text.strip(), description=description.strip() or None)


def run_refined(pipe: Any, run: Any, *, as_json: bool, interactive: bool = False, auto_feedback: int = 0,
                candidates: int = 1) -> Any:
    """Run ``run``'s first iteration, then refine it (interactively, automatically), printing each outcome."""
    from t2r_core.cli.training import _execute
    from t2r_core.feedback import refine
    from t2r_core.generation import make_backend

    if candidates > 1:
        run.iteration()["candidates"] = candidates
        run.save()
    pipe.backend = make_backend(pipe.config)  # one LLM session across the iterations (replay plays it in order)
    res = _execute(pipe, run, as_json)
    _show(res, err=as_json)
    if interactive:
        res = refine(pipe, str(run.path), iterations=10_000, candidates=candidates,
                     ask=lambda r: _ask(r, err=as_json),
                     on_result=lambda r: _show(r, err=as_json))
    if auto_feedback:
        res = refine(pipe, str(run.path), iterations=auto_feedback, auto=True, candidates=candidates,
                     on_result=lambda r: _show(r, err=as_json))
    return res


def register(cli: click.Group) -> None:
    @cli.command("feedback")
    @click.argument("run_ref", metavar="RUN")
    @click.option("--text", "text", default=None, help="what is wrong or missing, in plain language")
    @click.option("--description", default=None,
                  help="what you saw in the rollout (the prompt's 'what we saw'; default: the measured outcome)")
    @click.option("--auto", "auto", is_flag=True,
                  help="no human text: describe the training outcome (success curve, per-term statistics) instead")
    @click.option("--candidates", type=click.IntRange(min=1), default=1, show_default=True,
                  help="rewards generated for this iteration; each is trained, the best is kept")
    @click.option("--reward", "reward_file", default=None, type=click.Path(exists=True, dir_okay=False),
                  help="train this reward file as the next iteration instead of generating one")
    @click.option("--llm", default=None, help="LLM backend or model for this iteration (default: the run's)")
    @set_option
    @click.option("--progress/--no-progress", default=None, help="progress bars (default: when on a terminal)")
    @json_option
    @click.pass_obj
    def feedback_cmd(state, run_ref, text, description, auto, candidates, reward_file, llm, sets, progress,
                     as_json) -> None:
        """Start the next iteration of RUN from feedback: prompt -> repair -> train -> evaluate -> report.

        The previous reward, what was seen (--description) and the feedback
        (--text) form the next prompt; iterations are kept as iter-N/.
        """
        from t2r_core.api import _merge, _validated
        from t2r_core.cli.training import _finish, _logger, _progress
        from t2r_core.feedback import auto_feedback, human_feedback
        from t2r_core.pipeline import Pipeline
        from t2r_core.runs import RunStore

        if not text and not auto and not reward_file:
            raise click.UsageError("give --text \"what to change\" (or --auto for automatic feedback)")
        base = state.config()
        run = RunStore(base.runs_dir).open(run_ref)
        over: dict[str, Any] = parse_sets(sets)
        if llm:
            over.setdefault("llm", {})["model"] = llm
        cfg = _validated(_merge(run.data["config"], over))
        cfg.runs_dir = str(run.path.parent)
        prog = _progress(progress)
        pipe = Pipeline(cfg, log=_logger(as_json, prog), progress=prog)
        click.echo(f"run {run.id}: iteration {run.iteration()['n'] + 1}", err=as_json)
        if auto and not text:
            res = auto_feedback(pipe, str(run.path), candidates=candidates)
        else:
            code = open(reward_file).read() if reward_file else None
            res = human_feedback(pipe, str(run.path), text or "", description=description, candidates=candidates,
                                 reward_code=code)
        if not as_json:
            _show(res)
            return
        _finish(res, as_json)

    @cli.command("terms")
    @click.argument("run_ref", metavar="RUN")
    @click.option("--iteration", "n", type=int, default=None, help="iteration (default: the latest)")
    @json_option
    @click.pass_obj
    def terms_cmd(state, run_ref, n, as_json) -> None:
        """Per-term reward statistics of RUN over its evaluation checkpoints (what automatic feedback sees)."""
        from t2r_core.feedback import describe_outcome, term_summary
        from t2r_core.runs import RunStore

        run = RunStore(state.config().runs_dir).open(run_ref)
        n = n or run.iteration()["n"]
        if as_json:
            click.echo(json.dumps(term_summary(run, n), indent=2))
            return
        click.echo(describe_outcome(run, n))
