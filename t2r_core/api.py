"""The Python API: :class:`Text2Reward`.

::

    from t2r_core import Text2Reward

    t2r = Text2Reward(llm="library", steps=40_000, seeds=[0, 1])
    res = t2r.run("mujoco/hopper-move-forward")
    print(res.success_rate, res.report_path)
    res.curves[0]            # [EvalPoint(steps, success_rate, ...), ...]

    t2r.train("mujoco/hopper-move-forward", reward="expert")   # or "oracle", or a file path / code
    t2r.evaluate(res.id, episodes=20, video=True)
    t2r.generate("mujoco/hopper-move-forward", instruction="Hop backwards.")
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from t2r_core.config import Config, load_config
from t2r_core.pipeline import Pipeline, RunResult

__all__ = ["Text2Reward", "RunResult", "EvalResult"]

# flat shortcuts -> config keys
_SHORTCUTS = {
    "llm": ("llm", "model"),
    "model": ("llm", "model"),
    "temperature": ("llm", "temperature"),
    "trainer": ("trainer", "name"),
    "steps": ("trainer", "total_steps"),
    "total_steps": ("trainer", "total_steps"),
    "seeds": ("trainer", "seeds"),
    "hyperparams": ("trainer", "hyperparams"),
    "eval_every": ("trainer", "eval_every"),
    "eval_episodes": ("trainer", "eval_episodes"),
    "checkpoint_every": ("trainer", "checkpoint_every"),
    "video": ("trainer", "video"),
    "video_every": ("trainer", "video_every"),
    "device": ("trainer", "device"),
}


_SECTIONS = {"llm", "retriever", "trainer", "validation", "plugins"}


def _overrides(kw: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in kw.items():
        if v is None:
            continue
        if k in _SHORTCUTS and not (k in _SECTIONS and isinstance(v, Mapping)):  # llm="x" vs llm={...}
            sec, key = _SHORTCUTS[k]
            out.setdefault(sec, {})[key] = v
        else:  # a section dict ({"llm": {...}}) or a top-level key (runs_dir)
            if isinstance(v, Mapping) and isinstance(out.get(k), dict):
                out[k].update(v)
            else:
                out[k] = dict(v) if isinstance(v, Mapping) else v
    return out


@dataclass
class EvalResult:
    """A fresh evaluation of a run's final policies (``Text2Reward.evaluate``)."""

    run_id: str
    path: Path
    success_rate: float
    success_std: float
    episodes: int
    seeds: dict[str, dict[str, float]]  # seed -> success_rate, mean_reward_return, mean_env_return, episodes
    video_path: Path | None = None
    report_path: Path | None = None


class Text2Reward:
    """Generate, train, evaluate and report, from Python.

    ``config`` is a :class:`~t2r_core.config.Config` (or None to load
    ``t2r.toml`` / ``config_path``); keyword overrides are either config
    sections (``llm={"model": "gpt-4"}``) or shortcuts: ``llm``, ``trainer``,
    ``steps``, ``seeds``, ``hyperparams``, ``eval_every``, ``eval_episodes``,
    ``checkpoint_every``, ``video``, ``device``, ``runs_dir``.
    """

    def __init__(
        self,
        config: Config | None = None,
        config_path: str | os.PathLike[str] | None = None,
        *,
        log: Callable[[str], None] | None = None,
        progress: bool = False,
        **overrides: Any,
    ) -> None:
        ov = _overrides(overrides)
        if config is None:
            config = load_config(config_path, overrides=ov)
        elif ov:
            config = _validated(_merge(config.to_dict(), ov))
        self.config = config
        self.log = log
        self.progress = progress

    def _pipeline(self, **overrides: Any) -> Pipeline:
        cfg = self.config
        ov = _overrides(overrides)
        if ov:
            cfg = _validated(_merge(cfg.to_dict(), ov))
        return Pipeline(cfg, log=self.log, progress=self.progress)

    # ---------------------------------------------------------------- stages
    def generate(self, task: str, *, instruction: str | None = None, out_dir: str | os.PathLike[str] | None = None,
                 **kw: Any) -> Any:
        """One reward candidate for ``task`` (a :class:`~t2r_core.generation.GenerationResult`)."""
        from t2r_core.generation import generate

        pipe = self._pipeline()
        spec, _ = pipe.task(task)
        return generate(spec, config=pipe.config, instruction=instruction, out_dir=out_dir, log=self.log, **kw)

    def train(
        self,
        task: str,
        reward: str = "expert",
        *,
        seeds: Sequence[int] | None = None,
        steps: int | None = None,
        trainer: str | None = None,
        **overrides: Any,
    ) -> RunResult:
        """Train on a given reward: ``"expert"``, ``"oracle"``, a file path, or reward source code."""
        pipe = self._pipeline(seeds=list(seeds) if seeds is not None else None, steps=steps, trainer=trainer,
                              **overrides)
        source, code, path = reward_source(reward)
        run = pipe.create_run(task, reward=source, reward_code=code, reward_file=path)
        return pipe.execute(run)

    def run(
        self,
        task: str,
        *,
        instruction: str | None = None,
        llm: str | None = None,
        seeds: Sequence[int] | None = None,
        steps: int | None = None,
        trainer: str | None = None,
        **overrides: Any,
    ) -> RunResult:
        """generate -> validate -> train -> evaluate -> report."""
        pipe = self._pipeline(llm=llm, seeds=list(seeds) if seeds is not None else None, steps=steps,
                              trainer=trainer, **overrides)
        run = pipe.create_run(task, reward="generate", instruction=instruction)
        return pipe.execute(run)

    def iterate(self, run: str | os.PathLike[str], *, feedback: str | None = None,
                reward_code: str | None = None) -> RunResult:
        """Append a feedback iteration (``iter-(N+1)``) to a run and run it; earlier iterations are kept.

        Without ``reward_code`` the reward is generated again from the
        previous code, what was observed and ``feedback``.
        """
        from t2r_core.runs import RunStore

        r = RunStore(self.config.runs_dir).open(str(run))
        cfg = _validated(r.data["config"])
        cfg.runs_dir = str(r.path.parent)
        pipe = Pipeline(cfg, log=self.log, progress=self.progress)
        return pipe.add_iteration(str(r.path), feedback=feedback, reward_code=reward_code)

    def _run_pipeline(self, run: str | os.PathLike[str], **overrides: Any) -> tuple[Pipeline, Any]:
        """A pipeline with the configuration a stored run was started with (plus ``overrides``)."""
        from t2r_core.runs import RunStore

        r = RunStore(self.config.runs_dir).open(str(run))
        data = r.data["config"]
        ov = _overrides(overrides)
        cfg = _validated(_merge(data, ov) if ov else data)
        cfg.runs_dir = str(r.path.parent)
        return Pipeline(cfg, log=self.log, progress=self.progress), r

    def feedback(self, run: str | os.PathLike[str], *, text: str, description: str | None = None,
                 candidates: int = 1, **overrides: Any) -> RunResult:
        """Human feedback (paper, stage 3): the next iteration from ``text`` and what was seen (``description``).

        The previous reward, ``description`` (plus the measured outcome) and
        ``text`` form the feedback prompt; the new reward is repaired, trained,
        evaluated and reported with a diff. ``overrides`` (e.g. ``llm=...``)
        change the run's configuration for this iteration.
        """
        from t2r_core.feedback import human_feedback

        pipe, r = self._run_pipeline(run, **overrides)
        return human_feedback(pipe, str(r.path), text, description=description, candidates=candidates)

    def refine(
        self,
        run_or_task: str | os.PathLike[str],
        *,
        iterations: int,
        auto: bool = True,
        candidates: int = 1,
        ask: Callable[[RunResult], Any] | None = None,
        instruction: str | None = None,
        **overrides: Any,
    ) -> RunResult:
        """Add ``iterations`` refinement iterations to a run (or to a new run of a task).

        Given a task id, the run is created and its first iteration run first
        (with ``candidates`` rewards). Each further iteration reflects
        automatically on the last (``auto``: success curve, per-term
        statistics, constant terms) or, with ``ask(result) -> Asked | None``,
        takes a person's feedback; an empty answer stops. Returns the last
        iteration's result.
        """
        from t2r_core.errors import RunError
        from t2r_core.feedback import refine
        from t2r_core.generation import make_backend
        from t2r_core.runs import RunStore

        try:
            RunStore(self.config.runs_dir).open(str(run_or_task))
            is_run = True
        except RunError:
            is_run = False
        if is_run:
            pipe, r = self._run_pipeline(run_or_task, **overrides)
        else:
            pipe = self._pipeline(**overrides)
            r = pipe.create_run(str(run_or_task), reward="generate", instruction=instruction)
            if candidates > 1:
                r.iteration()["candidates"] = candidates
                r.save()
        pipe.backend = make_backend(pipe.config)  # one LLM session across the iterations
        if not is_run:
            pipe.execute(r)
        return refine(pipe, str(r.path), iterations=iterations, auto=auto, candidates=candidates, ask=ask)

    def resume(self, run: str | os.PathLike[str]) -> RunResult:
        """Continue a run that was interrupted (or killed), with the configuration it was started with."""
        return resume(run, runs_dir=self.config.runs_dir, log=self.log, progress=self.progress)

    def evaluate(self, run: str | os.PathLike[str], *, episodes: int | None = None, video: bool = False) -> EvalResult:
        """Evaluate a run's final policies afresh, by the task's success criterion."""
        pipe = self._pipeline()
        r = pipe.store.open(str(run))
        out = pipe.evaluate_run(str(r.path), episodes=episodes, video=video)
        return EvalResult(
            run_id=r.id, path=r.path, success_rate=out["success_rate"], success_std=out["success_std"],
            episodes=out["episodes"], seeds=out["seeds"],
            video_path=(r.path / out["video"]) if out.get("video") else None,
            report_path=r.path / "report.html",
        )

    def result(self, run: str | os.PathLike[str]) -> RunResult:
        """The current state of a run."""
        pipe = self._pipeline()
        return pipe.result(pipe.store.open(str(run)))


def resume(
    ref: str | os.PathLike[str], *, runs_dir: str = "runs", log: Callable[[str], None] | None = None,
    progress: bool = False,
) -> RunResult:
    """Resume a run with the configuration stored in its ``run.json``."""
    from t2r_core.runs import RunStore

    run = RunStore(runs_dir).open(str(ref))
    cfg = _validated(run.data["config"])
    cfg.runs_dir = str(run.path.parent)
    return Pipeline(cfg, log=log, progress=progress).resume(str(run.path))


def reward_source(reward: str) -> tuple[str, str | None, str | None]:
    """``(source, code, path)`` for ``--reward``: ``oracle``, ``expert``, a file, or code."""
    if reward in ("oracle", "expert"):
        return reward, None, None
    p = Path(reward)
    if "\n" not in reward and p.is_file():
        return "file", p.read_text(), str(p.resolve())
    if "def compute_dense_reward" in reward:
        return "file", reward, None
    from t2r_core.errors import RunError

    raise RunError(f"--reward must be 'oracle', 'expert' or a reward file; {reward!r} is none of them")


def _validated(data: dict[str, Any]) -> Config:
    """``Config.model_validate`` with the CLI's error messages (a ConfigError naming the key)."""
    from pydantic import ValidationError

    from t2r_core.config import _format_error
    from t2r_core.errors import ConfigError

    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_error(exc, {})) from None


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out
