"""``t2r train``, ``t2r eval``, ``t2r run`` and ``t2r runs``.

Heavy imports (torch, simulators) happen inside the commands.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import click

from t2r_core.cli import json_option
from t2r_core.cli.feedback import refine_options, run_refined, wants_refinement


def _parse_hp(items: tuple[str, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise click.BadParameter(f"expected KEY=VALUE, got {item!r}", param_hint="--hp")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except ValueError:
            out[k.strip()] = v
    return out


def _seeds(text: str | None) -> list[int] | None:
    from t2r_core.pipeline import seeds_from

    try:
        return seeds_from(text)
    except ValueError:
        raise click.BadParameter(f"seeds must look like 0,1,2 or 0-4 (got {text!r})", param_hint="--seeds") from None


def _logger(as_json: bool, progress: bool = False):
    """Log lines: stdout (stderr with --json); through tqdm.write while progress bars are drawn."""
    if progress:
        from tqdm.auto import tqdm

        def log_bar(msg: str) -> None:
            tqdm.write(msg, file=sys.stderr if as_json else sys.stdout)

        return log_bar

    def log(msg: str) -> None:
        click.echo(msg, err=as_json)

    return log


def _progress(flag: bool | None) -> bool:
    return sys.stderr.isatty() if flag is None else flag


def _training_options(f):
    f = click.option("--trainer", default=None, help="trainer name (default: the task's; e.g. sb3-ppo, sb3-sac)")(f)
    f = click.option("--steps", type=int, default=None, help="environment steps per seed (default: the task's)")(f)
    f = click.option("--seeds", default=None, help="training seeds, e.g. 0,1,2 (mean ± std is reported)")(f)
    f = click.option("--eval-every", type=int, default=None, help="steps between evaluations")(f)
    f = click.option("--episodes", "eval_episodes", type=int, default=None, help="episodes per evaluation")(f)
    f = click.option("--hp", multiple=True, metavar="KEY=VALUE", help="hyper-parameter override (repeatable)")(f)
    f = click.option("--video/--no-video", default=None, help="record a rollout video of the final policy")(f)
    f = click.option("--video-every", type=int, default=None, metavar="N",
                     help="also record a video of the policy every N steps of training")(f)
    f = click.option("--progress/--no-progress", default=None, help="progress bars (default: when on a terminal)")(f)
    return f


def _overrides(trainer, steps, seeds, eval_every, eval_episodes, hp, video, video_every=None, llm=None) -> dict:
    return {
        "llm": {"model": llm},
        "trainer": {
            "name": trainer,
            "total_steps": steps,
            "seeds": _seeds(seeds),
            "eval_every": eval_every,
            "eval_episodes": eval_episodes,
            "hyperparams": _parse_hp(hp) or None,
            "video": video,
            "video_every": video_every,
        },
    }


def _finish(res, as_json: bool) -> None:
    """Print the outcome: success rate and the report's path (or JSON)."""
    if as_json:
        click.echo(json.dumps(_result_dict(res), indent=2, default=str))
        return
    click.echo(res.summary())
    if res.report_path is not None:
        click.echo(f"report: {res.report_path}")
    if res.video_path is not None:
        click.echo(f"video: {res.video_path}")


def _result_dict(res) -> dict[str, Any]:
    return {
        "id": res.id,
        "path": str(res.path),
        "task": res.task_id,
        "state": res.state,
        "iteration": res.iteration,
        "success_rate": res.success_rate,
        "success_std": res.success_std,
        "seeds": {
            str(s.seed): {"state": s.state, "steps": s.steps, "success_rate": s.success_rate,
                          "curve": [p.__dict__ for p in s.curve]}
            for s in res.seeds
        },
        "report": str(res.report_path) if res.report_path else None,
        "video": str(res.video_path) if res.video_path else None,
        "plot": str(res.plot_path) if res.plot_path else None,
        "error": res.error,
    }


def _execute(pipe, run, as_json: bool):
    from t2r_core.errors import T2RError

    click.echo(f"run {run.id}: {run.path}", err=as_json)
    try:
        return pipe.execute(run)
    except T2RError:
        click.echo(f"the run is kept in {run.path} (state: failed; see run.json and report.html)", err=True)
        raise


def register(cli: click.Group) -> None:
    @cli.command("train")
    @click.argument("task")
    @click.option("--reward", "reward", required=True, metavar="FILE|oracle|expert",
                  help="a reward file, 'expert' (the adapter's expert reward) or 'oracle' (the env's own)")
    @_training_options
    @json_option
    @click.pass_obj
    def train_cmd(state, task, reward, trainer, steps, seeds, eval_every, eval_episodes, hp, video, video_every,
                  progress, as_json) -> None:
        """Train TASK on a given reward, evaluate it and write the report."""
        from t2r_core.api import reward_source
        from t2r_core.pipeline import Pipeline

        cfg = state.config(_overrides(trainer, steps, seeds, eval_every, eval_episodes, hp, video, video_every))
        pipe = Pipeline(cfg, log=_logger(as_json, _progress(progress)), progress=_progress(progress))
        source, code, path = reward_source(reward)
        run = pipe.create_run(task, reward=source, reward_code=code, reward_file=path)
        _finish(_execute(pipe, run, as_json), as_json)

    @cli.command("run")
    @click.argument("task", required=False)
    @click.option("--instruction", default=None, help="the goal in plain language (default: the task's)")
    @click.option("--llm", default=None, help="LLM backend or model (library, replay, gpt-4, ollama/...)")
    @click.option("--record", default=None, type=click.Path(dir_okay=False),
                  help="also write the LLM calls to a session file the replay backend plays back (llm.record)")
    @click.option("--resume", "resume_ref", default=None, metavar="RUN", help="continue an interrupted run")
    @_training_options
    @refine_options
    @json_option
    @click.pass_obj
    def run_cmd(state, task, instruction, llm, resume_ref, trainer, steps, seeds, eval_every, eval_episodes, hp,
                video, video_every, progress, as_json, record=None, **refine) -> None:
        """generate -> validate -> train -> evaluate -> report for TASK."""
        from t2r_core.pipeline import Pipeline

        log = _logger(as_json, _progress(progress))
        if resume_ref:
            from t2r_core.api import resume

            cfg = state.config()
            log(f"resuming {resume_ref}")
            res = resume(resume_ref, runs_dir=cfg.runs_dir, log=log, progress=_progress(progress))
            _finish(res, as_json)
            return
        if not task:
            raise click.UsageError("give a TASK (see `t2r tasks list`) or --resume RUN")
        cfg = state.config(_overrides(trainer, steps, seeds, eval_every, eval_episodes, hp, video, video_every,
                                      llm=llm))
        if record:
            cfg.llm.record = record
        pipe = Pipeline(cfg, log=log, progress=_progress(progress))
        run = pipe.create_run(task, reward="generate", instruction=instruction)
        if wants_refinement(refine):  # --interactive, --auto-feedback N, --candidates K (t2r_core.cli.feedback)
            _finish(run_refined(pipe, run, as_json=as_json, **refine), as_json)
            return
        _finish(_execute(pipe, run, as_json), as_json)

    @cli.command("eval")
    @click.argument("run_ref", metavar="RUN")
    @click.option("--episodes", type=int, default=None, help="episodes per seed (default: the run's)")
    @click.option("--video", is_flag=True, help="also record a rollout video")
    @click.option("--progress/--no-progress", default=None, help="progress bar (default: when on a terminal)")
    @json_option
    @click.pass_obj
    def eval_cmd(state, run_ref, episodes, video, progress, as_json) -> None:
        """Evaluate the final policies of RUN afresh by the task's success criterion."""
        from t2r_core.config import Config
        from t2r_core.pipeline import Pipeline
        from t2r_core.runs import RunStore

        base = state.config()
        run = RunStore(base.runs_dir).open(run_ref)
        cfg = Config.model_validate(run.data["config"])
        cfg.runs_dir = str(run.path.parent)
        pipe = Pipeline(cfg, log=_logger(as_json), progress=_progress(progress))
        out = pipe.evaluate_run(str(run.path), episodes=episodes, video=video)
        if as_json:
            click.echo(json.dumps(out, indent=2))
            return
        sr = f"{out['success_rate']:.1%}"
        if len(out["seeds"]) > 1:
            sr += f" ± {out['success_std']:.1%} over {len(out['seeds'])} seeds"
        click.echo(f"success rate: {sr} ({out['episodes']} episodes per seed)")
        if out.get("video"):
            click.echo(f"video: {run.path / out['video']}")
        click.echo(f"report: {run.path / 'report.html'}")

    @cli.group("runs")
    def runs() -> None:
        """Stored runs."""

    @runs.command("list")
    @json_option
    @click.pass_obj
    def runs_list(state, as_json) -> None:
        """Every run: id, task, state, success rate."""
        from t2r_core.runs import RunStore

        cfg = state.config()
        items = RunStore(cfg.runs_dir).list()
        rows = []
        for r in items:
            ev = r.iterations[-1]["stages"]["evaluate"] if r.iterations else {}
            rows.append({"id": r.id, "task": r.task_id, "state": r.state, "iterations": len(r.iterations),
                         "success_rate": ev.get("success_rate"), "path": str(r.path)})
        if as_json:
            click.echo(json.dumps(rows, indent=2))
            return
        for row in rows:
            sr = "-" if row["success_rate"] is None else f"{row['success_rate']:.0%}"
            click.echo(f"{row['id']}  {row['task']}  {row['state']}  iters={row['iterations']}  success={sr}")

    @runs.command("compare")
    @click.argument("run_refs", metavar="RUN...", nargs=-1, required=True)
    @click.option("--out", "out_path", default="compare.png", show_default=True, type=click.Path(dir_okay=False),
                  help="where to write the PNG")
    @click.pass_obj
    def runs_compare(state, run_refs, out_path) -> None:
        """Plot the success curves of several runs on one figure (e.g. a generated reward vs the oracle)."""
        from t2r_core.evaluation import plot_success, read_curve
        from t2r_core.runs import RunStore

        cfg = state.config()
        store = RunStore(cfg.runs_dir)
        series = {}
        tasks = set()
        for ref in run_refs:
            r = store.open(ref)
            it = r.iteration()
            tasks.add(r.task_id)
            label = {"generate": f"generated ({r.data.get('llm') or 'llm'})", "file": "reward file"}.get(
                it["reward_source"], it["reward_source"])
            if label in series:
                label = f"{label} [{r.id}]"
            series[label] = [read_curve(p) for p in sorted(r.iter_dir(it["n"]).glob("seed-*/curves.csv"))]
        out = plot_success(series, out_path, title=", ".join(sorted(tasks)))
        click.echo(f"plot: {out}")

    @runs.command("show")
    @click.argument("run_ref", metavar="RUN")
    @click.pass_obj
    def runs_show(state, run_ref) -> None:
        """Print a run's run.json."""
        from t2r_core.runs import RunStore

        cfg = state.config()
        click.echo(json.dumps(RunStore(cfg.runs_dir).open(run_ref).data, indent=2))
