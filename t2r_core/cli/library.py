"""``t2r library``: the few-shot pool of verified (instruction, reward code) pairs.

- ``t2r library list [--family F] [--json]``
- ``t2r library search TEXT [--family F] [-k K] [--exclude-task T] [--json]``
- ``t2r library add RUN [--iteration N] [--min-success X] [--force]``
- ``t2r library rebuild``

Every command works on whatever retriever the configuration selects
(``retriever.name``; ``auto`` = ``chroma`` when installed, else ``lexical``).
"""

from __future__ import annotations

import ast
import csv
import json
import statistics
from pathlib import Path
from typing import Any

import click

from t2r_core.cli import json_option

__all__ = ["register", "resolve_retriever", "example_from_run"]


def resolve_retriever(config: Any) -> Any:
    """The retriever ``config`` selects: :func:`t2r_core.generation.make_retriever`, as prompts use."""
    from t2r_core.generation import make_retriever

    return make_retriever(config)


# ---------------------------------------------------------------- runs -> examples
def _num(v: Any) -> float | None:
    try:
        return None if v is None or isinstance(v, bool) else float(v)
    except (TypeError, ValueError):
        return None


def _curve_final(seed_dir: Path) -> float | None:
    f = seed_dir / "curves.csv"
    if not f.is_file():
        return None
    try:
        with f.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, csv.Error):
        return None
    return _num(rows[-1].get("success_rate")) if rows else None


def _iteration_success(run_dir: Path, it: dict[str, Any]) -> float | None:
    """The measured success rate of one iteration (mean over seeds of the final evaluation)."""
    for src in (it, it.get("stages", {}).get("evaluate", {}), it.get("stages", {}).get("train", {})):
        for key in ("success_rate", "final_success_rate", "mean_success_rate"):
            v = _num((src or {}).get(key))
            if v is not None:
                return v
    per_seed = []
    for seed, rec in (it.get("seeds") or {}).items():
        v = None
        for key in ("final_success_rate", "success_rate"):
            v = _num((rec or {}).get(key))
            if v is not None:
                break
        if v is None:
            v = _curve_final(run_dir / it.get("dir", f"iter-{it.get('n', 1)}") / f"seed-{seed}")
        if v is not None:
            per_seed.append(v)
    if not per_seed:
        idir = run_dir / it.get("dir", f"iter-{it.get('n', 1)}")
        per_seed = [v for d in sorted(idir.glob("seed-*")) if (v := _curve_final(d)) is not None]
    return statistics.fmean(per_seed) if per_seed else None


def _open_run(ref: str, runs_dir: str | Path) -> tuple[Path, dict[str, Any]]:
    from t2r_core.errors import RunError

    try:
        from t2r_core.runs import RunStore
    except ImportError:  # pragma: no cover - the run store is part of the core
        RunStore = None
    if RunStore is not None:
        run = RunStore(runs_dir).open(ref)
        return Path(run.path), dict(run.data)
    for p in (Path(ref), Path(runs_dir) / ref):
        f = p / "run.json"
        if f.is_file():
            return p, json.loads(f.read_text())
    raise RunError(f"no run {ref!r} (looked in {runs_dir})")


def example_from_run(
    ref: str | Path,
    *,
    runs_dir: str | Path = "runs",
    iteration: int | None = None,
) -> Any:
    """A :class:`RewardExample` from a finished run: its best (or the given) iteration's reward.

    The run is ``runs/<id>/`` as written by :mod:`t2r_core.runs` (``run.json``
    with ``iterations``, ``iter-N/reward.py``, success rates in the iteration
    record or the seeds' ``curves.csv``), or a plain directory with
    ``run.json`` (``{"task", "instruction", "success_rate"}``) and
    ``reward.py``. Provenance is ``run:<id>``; the success rate is recorded.
    """
    from t2r_core.errors import RunError
    from t2r_core.protocols import RewardExample

    run_dir, data = _open_run(str(ref), runs_dir)
    run_id = str(data.get("id") or run_dir.name)
    task_id = data.get("task") or data.get("task_id")
    if not task_id or "/" not in str(task_id):
        raise RunError(f"{run_dir / 'run.json'}: no task id of the form family/name")
    task_id = str(task_id)

    chosen: dict[str, Any] | None = None
    code_path: Path | None = None
    rate: float | None = None
    its = [it for it in data.get("iterations") or [] if isinstance(it, dict)]
    if its:
        cands = []
        for it in its:
            p = run_dir / it.get("dir", f"iter-{it.get('n')}") / "reward.py"
            if p.is_file():
                cands.append((it, p, _iteration_success(run_dir, it)))
        if iteration is not None:
            cands = [c for c in cands if c[0].get("n") == iteration]
            if not cands:
                raise RunError(f"run {run_id} has no iteration {iteration} with a reward.py")
        if cands:
            # the best measured iteration; the latest among equals (and when none is measured)
            chosen, code_path, rate = max(cands, key=lambda c: (-1.0 if c[2] is None else c[2], c[0].get("n", 0)))
    if code_path is None:
        if iteration is not None and not its:
            raise RunError(f"run {run_id} has no iterations")
        p = run_dir / "reward.py"
        if not p.is_file() and its and all(it.get("reward_source") in ("oracle", "env") for it in its):
            raise RunError(f"run {run_id} trained on the environment's own reward: there is no reward code to add")
        if not p.is_file():
            raise RunError(f"run {run_id}: no reward.py (looked in {run_dir} and its iter-N/ folders)")
        code_path = p
    if rate is None:
        rate = _num(data.get("success_rate"))
        if rate is None:
            rate = _num((data.get("result") or {}).get("success_rate"))

    code = code_path.read_text()
    try:
        tree = ast.parse(code)
    except SyntaxError as exc:
        raise RunError(f"{code_path}: not valid Python: {exc}") from None
    if not any(isinstance(n, ast.FunctionDef) and n.name == "compute_dense_reward" for n in tree.body):
        raise RunError(f"{code_path}: defines no compute_dense_reward(self, action)")

    instruction = (chosen or {}).get("instruction") or data.get("instruction")
    if not instruction:
        try:
            from t2r_core import get_task

            instruction = get_task(task_id)[0].instruction
        except Exception:
            instruction = None
    if not instruction:
        raise RunError(f"run {run_id}: no instruction in run.json and task {task_id!r} is not installed")

    return RewardExample(
        instruction=str(instruction),
        code=code,
        task_id=task_id,
        family=task_id.split("/", 1)[0],
        provenance=f"run:{run_id}",
        success_rate=rate,
    )


# ---------------------------------------------------------------- CLI
def _short(text: str, n: int = 70) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 1] + "…"


def _rate(v: float | None) -> str:
    return "-" if v is None else f"{v:.0%}"


def register(cli: click.Group) -> None:
    @cli.group("library")
    def library() -> None:
        """The few-shot pool: verified (instruction, reward code) pairs."""

    @library.command("list")
    @click.option("--family", default=None, help="only this environment family")
    @json_option
    @click.pass_obj
    def library_list(state: Any, family: str | None, as_json: bool) -> None:
        """Every pool entry: task, provenance, success rate, instruction."""
        retriever = resolve_retriever(state.config())
        items = retriever.list(family)
        if as_json:
            click.echo(json.dumps([e.to_dict() for e in items], indent=2))
            return
        from t2r_core.cli.core_cmds import _table

        rows = [[e.task_id, e.provenance, _rate(e.success_rate), _short(e.instruction)] for e in items]
        where = getattr(retriever, "path", None)
        title = f"pool ({retriever.name}{', ' + str(where) if where else ''}): {len(items)} entries"
        _table(title, ["task", "provenance", "success", "instruction"], rows)

    @library.command("search")
    @click.argument("text")
    @click.option("--family", default=None, help="only this environment family")
    @click.option("-k", "k", type=click.IntRange(0, 100), default=None, help="how many (default: retriever.k)")
    @click.option("--exclude-task", default=None, help="leave out this task's entries (as a prompt for it does)")
    @click.option("--code", "show_code", is_flag=True, help="print the reward code of each hit")
    @json_option
    @click.pass_obj
    def library_search(
        state: Any,
        text: str,
        family: str | None,
        k: int | None,
        exclude_task: str | None,
        show_code: bool,
        as_json: bool,
    ) -> None:
        """The entries nearest to TEXT, best first."""
        cfg = state.config()
        retriever = resolve_retriever(cfg)
        hits = retriever.query(text, cfg.retriever.k if k is None else k, family=family, exclude_task=exclude_task)
        if as_json:
            click.echo(json.dumps([{"score": round(h.score, 6), **h.example.to_dict()} for h in hits], indent=2))
            return
        if not hits:
            click.echo("no match" + (f" in family {family!r}" if family else ""))
            return
        for i, h in enumerate(hits, 1):
            e = h.example
            click.echo(f"{i}. {h.score:.3f}  {e.task_id}  [{e.provenance}, success {_rate(e.success_rate)}]")
            click.echo(f"   {e.instruction}")
            if show_code:
                click.echo("\n".join("   " + line for line in e.code.rstrip().splitlines()))

    @library.command("add")
    @click.argument("run")
    @click.option("--iteration", type=int, default=None, help="this iteration (default: the best measured one)")
    @click.option(
        "--min-success",
        type=click.FloatRange(0.0, 1.0),
        default=0.1,
        show_default=True,
        help="refuse rewards whose measured success rate is lower",
    )
    @click.option("--force", is_flag=True, help="add even without a measured success rate or below --min-success")
    @json_option
    @click.pass_obj
    def library_add(
        state: Any, run: str, iteration: int | None, min_success: float, force: bool, as_json: bool
    ) -> None:
        """Add a run's verified reward to the pool (RUN: a run id, 'latest', or a path)."""
        from t2r_core.errors import RunError

        cfg = state.config()
        ex = example_from_run(run, runs_dir=cfg.runs_dir, iteration=iteration)
        if not force:
            if ex.success_rate is None:
                raise RunError(
                    f"run {ex.provenance[4:]} has no measured success rate: train and evaluate it first, "
                    "or pass --force to add it unverified"
                )
            if ex.success_rate < min_success:
                raise RunError(
                    f"run {ex.provenance[4:]} reached a success rate of {ex.success_rate:.0%} < --min-success "
                    f"{min_success:.0%}; pass --force to add it anyway"
                )
        retriever = resolve_retriever(cfg)
        retriever.add([ex])
        if as_json:
            click.echo(json.dumps({"added": ex.to_dict(), "retriever": retriever.name}, indent=2))
            return
        click.echo(f"added {ex.key} ({ex.task_id}, success {_rate(ex.success_rate)}) to the {retriever.name} pool")

    @library.command("rebuild")
    @json_option
    @click.pass_obj
    def library_rebuild(state: Any, as_json: bool) -> None:
        """Re-seed from the installed adapters and re-index; entries added from runs are kept."""
        from t2r_core.errors import T2RError

        retriever = resolve_retriever(state.config())
        if not hasattr(retriever, "rebuild"):
            raise T2RError(f"retriever {retriever.name!r} cannot rebuild")
        n = retriever.rebuild()
        if as_json:
            click.echo(json.dumps({"retriever": retriever.name, "entries": n}))
            return
        click.echo(f"rebuilt the {retriever.name} pool: {n} entries")
