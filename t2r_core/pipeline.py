"""The pipeline: generate -> validate -> train (per seed) -> evaluate -> report.

Every stage records its state in the run's ``run.json`` (see
:mod:`t2r_core.runs`) before and after it works, so :meth:`Pipeline.resume`
continues a run killed at any point: finished stages and seeds are kept,
an unfinished seed restarts from its last checkpoint, and its ``curves.csv``
is cut back to that checkpoint so no point is counted twice.

Iterations are the unit of refinement: :meth:`Pipeline.add_iteration`
appends ``iter-(N+1)`` (with feedback text and the previous reward to build
on) and runs its stages; earlier iterations are never touched.
"""

from __future__ import annotations

import fcntl
import math
import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from t2r_core.config import Config
from t2r_core.errors import RewardCodeError, RunError, T2RError
from t2r_core.plugins import Registry
from t2r_core.protocols import EnvAbstraction, EvalPoint, TaskSpec, TrainContext, ValidationReport
from t2r_core.runs import Run, RunStore, atomic_write_json, atomic_write_text, error_record

__all__ = ["Pipeline", "RunResult", "SeedResult", "resolve_training"]

REWARD_SOURCES = ("generate", "file", "expert", "oracle")


@dataclass
class SeedResult:
    """One training seed of one iteration."""

    seed: int
    state: str
    steps: int
    success_rate: float | None
    curve: list[EvalPoint]
    dir: Path
    policy_path: Path | None = None


@dataclass
class RunResult:
    """What :class:`~t2r_core.api.Text2Reward` hands back for a run (its latest iteration)."""

    id: str
    path: Path
    task_id: str
    state: str
    iteration: int
    success_rate: float | None
    success_std: float | None
    seeds: list[SeedResult] = field(default_factory=list)
    report_path: Path | None = None
    video_path: Path | None = None
    plot_path: Path | None = None
    reward_path: Path | None = None
    error: dict[str, Any] | None = None

    @property
    def curves(self) -> dict[int, list[EvalPoint]]:
        """Seed -> its evaluation points."""
        return {s.seed: s.curve for s in self.seeds}

    def summary(self) -> str:
        """One line: success rate over seeds and where the report is."""
        if self.success_rate is None:
            sr = "n/a"
        else:
            sr = f"{self.success_rate:.1%}"
            if len(self.seeds) > 1 and self.success_std is not None:
                sr += f" ± {self.success_std:.1%} over {len(self.seeds)} seeds"
        return f"success rate: {sr}"


def resolve_training(
    config: Config, task: TaskSpec, trainer_name: str | None = None, *, registry: Registry | None = None
) -> dict[str, Any]:
    """Trainer name, merged hyper-parameters, total steps, eval and checkpoint intervals for ``task``."""
    from t2r_core.plugins import get_registry

    name = trainer_name or config.trainer.name or task.default_trainer
    reg = (registry or get_registry()).trainer(name)
    trainer = reg.factory()
    overrides = dict(config.trainer.hyperparams)
    if hasattr(trainer, "check_hyperparams"):
        hp = trainer.check_hyperparams(task, overrides)
    else:
        hp = {**dict(task.trainer_defaults.get(name, {})), **overrides}
    total = int(config.trainer.total_steps or hp.get("total_steps") or 100_000)
    eval_every = int(config.trainer.eval_every or hp.get("eval_every") or max(1000, total // 20))
    ckpt_every = int(config.trainer.checkpoint_every or hp.get("checkpoint_every") or eval_every)
    episodes = int(hp.get("eval_episodes") or config.trainer.eval_episodes)
    if config.trainer.eval_episodes != 5:  # an explicit setting wins over the task table
        episodes = config.trainer.eval_episodes
    return {
        "trainer": name,
        "hyperparams": hp,
        "total_steps": total,
        "eval_every": eval_every,
        "checkpoint_every": ckpt_every,
        "eval_episodes": episodes,
        "seeds": list(config.trainer.seeds),
    }


def _jsonable(d: Mapping[str, Any]) -> dict[str, Any]:
    import json

    return json.loads(json.dumps(dict(d), default=repr))


class Pipeline:
    """Runs (and resumes) the stages of runs under ``config.runs_dir``."""

    def __init__(
        self,
        config: Config,
        *,
        log: Callable[[str], None] | None = None,
        progress: bool = False,
        registry: Registry | None = None,
    ) -> None:
        from t2r_core.plugins import get_registry

        self.registry = registry or get_registry()
        self.config = config
        self.store = RunStore(config.runs_dir)
        self.log = log or (lambda msg: None)
        self.progress = progress
        self._descriptions: dict[str, str] = {}
        self.backend: Any = None  # an LLM backend kept across iterations (None: a fresh one per generation)

    # ------------------------------------------------------------------ runs
    def task(self, task_id: str) -> tuple[TaskSpec, EnvAbstraction]:
        return self.registry.task(task_id)

    def create_run(
        self,
        task_id: str,
        *,
        reward: str = "generate",
        instruction: str | None = None,
        reward_code: str | None = None,
        reward_file: str | None = None,
    ) -> Run:
        """A new run of ``task_id`` with its first iteration pending.

        ``reward`` is ``generate`` (an LLM writes it), ``file``, ``expert`` or ``oracle``.
        Unknown tasks, trainers and hyper-parameters fail here, before any work.
        """
        if reward not in REWARD_SOURCES:
            raise RunError(f"reward source must be one of {', '.join(REWARD_SOURCES)} (got {reward!r})")
        spec, abstraction = self.task(task_id)
        training = resolve_training(self.config, spec, registry=self.registry)
        if reward == "expert":
            reward_code = expert_code(spec, abstraction)
        if reward == "oracle" and not spec.has_oracle:
            self.log(f"note: {task_id} declares no meaningful oracle reward; training on the env's reward anyway")
        run = self.store.create(
            task_id=task_id,
            config=self.config.to_dict(),
            kind="run" if reward == "generate" else "train",
            instruction=instruction or spec.instruction,
            reward_source=reward,
            reward_file=reward_file,
            training=_jsonable(training),
            llm=self.config.llm.model if reward == "generate" else None,
        )
        it = run.add_iteration(reward_source=reward, instruction=run.data["instruction"])
        d = run.iter_dir(it["n"])
        if reward_code is not None:
            atomic_write_text(d / "reward.py", reward_code)
        if reward != "generate":
            run.set_stage(it["n"], "generate", "skipped", reason=f"reward from {reward}")
        if reward == "oracle":
            run.set_stage(it["n"], "validate", "skipped", reason="the env's own reward")
        return run

    def execute(self, run: Run) -> RunResult:
        """Run every unfinished stage of the run's latest iteration (also what ``resume`` does)."""
        with self._lock(run):
            return self._execute_locked(run)

    def _execute_locked(self, run: Run) -> RunResult:
        run.reload()
        it = run.iteration()
        n = it["n"]
        run.set_state("running")
        try:
            for stage, fn in (
                ("generate", self._generate),
                ("validate", self._validate),
                ("train", self._train),
                ("evaluate", self._evaluate),
                ("report", self._report),
            ):
                if run.stage(n, stage)["state"] in ("done", "skipped"):
                    continue
                self.log(f"[{run.id}] iter-{n}: {stage}")
                fn(run, n)
        except KeyboardInterrupt as exc:
            run.set_state("interrupted", error=error_record(exc))
            raise
        except BaseException as exc:
            run.set_state("failed", error=error_record(exc))
            self._try_report(run)
            raise
        run.set_state("done")
        self._try_report(run)  # the report shows the final state
        return self.result(run)

    def resume(self, ref: str) -> RunResult:
        """Continue a run (by id or path) from where it stopped."""
        run = self.store.open(ref)
        if run.state == "done":
            self.log(f"[{run.id}] already finished")
            return self.result(run)
        return self.execute(run)

    def add_iteration(self, ref: str, *, feedback: str | None = None, reward_code: str | None = None,
                      observation: str | None = None, description: str | None = None, candidates: int = 1,
                      automatic: bool = False) -> RunResult:
        """Append ``iter-(N+1)`` to a run and run it (the hook for feedback iterations).

        With ``reward_code`` the new iteration trains that code; otherwise it is
        generated again, with ``feedback`` and the previous iteration's reward
        handed to :func:`t2r_core.generation.generate`. ``observation`` is the
        prompt's "what we saw" (default: the measured outcome), ``description``
        the user's own words (recorded), ``candidates`` > 1 generates and
        trains that many rewards and keeps the best (:mod:`t2r_core.feedback`).
        """
        run = self.store.open(ref)
        with self._lock(run):
            run.reload()
            prev = run.iteration()
            source = "file" if reward_code is not None else "generate"
            it = run.add_iteration(reward_source=source, instruction=prev["instruction"], feedback=feedback)
            it["previous"] = prev["n"]
            for key, value in (("observation", observation), ("description", description),
                               ("candidates", candidates if candidates > 1 and reward_code is None else None),
                               ("automatic", automatic or None)):
                if value:
                    it[key] = value
            run.save()
            if reward_code is not None:
                atomic_write_text(run.iter_dir(it["n"]) / "reward.py", reward_code)
                run.set_stage(it["n"], "generate", "skipped", reason="reward given")
            return self._execute_locked(run)

    @contextmanager
    def _lock(self, run: Run):
        """One process per run: a second ``--resume`` of a live run is refused."""
        lock_path = run.path / ".lock"
        f = lock_path.open("a+")
        try:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RunError(f"run {run.id} is in progress in another process") from None
            f.seek(0)
            f.truncate()
            f.write(str(os.getpid()))
            f.flush()
            yield
        finally:
            f.close()

    # ---------------------------------------------------------------- stages
    def _generate(self, run: Run, n: int) -> None:
        from t2r_core.generation import generate

        if int(run.iteration(n).get("candidates") or 1) > 1:  # K rewards, each trained; the best is kept
            from t2r_core.feedback import run_candidates

            return run_candidates(self, run, n)
        spec, _ = self.task(run.task_id)
        it = run.iteration(n)
        d = run.iter_dir(n)
        feedback = None
        if it.get("previous"):
            from t2r_core.generation import Feedback

            prev_n = it["previous"]
            feedback = Feedback(
                previous_code=(run.iter_dir(prev_n) / "reward.py").read_text(),
                description=it.get("observation") or _observation(run, prev_n),
                text=it.get("feedback") or "",
            )
        with run.stage_running(n, "generate", llm=self.config.llm.model) as st:
            kwargs: dict[str, Any] = {"config": self.config, "instruction": it["instruction"], "out_dir": d,
                                      "log": self.log}
            if feedback is not None:
                kwargs["feedback"] = feedback
            if getattr(self, "backend", None) is not None:  # one backend across iterations (t2r_core.feedback)
                kwargs["backend"] = self.backend
            res = generate(spec, **kwargs)
            st.update(rounds=len(res.rounds), backend=str(res.backend), note=res.note)
            if res.report is not None and not (d / "validation.json").exists():
                atomic_write_json(d / "validation.json", res.report.to_dict())
            if res.candidate is None:
                rep = res.report
                raise RewardCodeError(rep.error_type or "no_code", rep.message or "no valid reward was generated")
            if not (d / "reward.py").exists():
                atomic_write_text(d / "reward.py", res.candidate.code)
            st.update(origin=res.candidate.origin, note=res.candidate.note or res.note)
        # generation validated the candidate it returns; record that verdict as the validate stage
        if res.report is not None:
            run.set_stage(n, "validate", "done" if res.report.valid else "failed", **_report_fields(res.report))

    def _validate(self, run: Run, n: int) -> None:
        spec, _ = self.task(run.task_id)
        code = (run.iter_dir(n) / "reward.py").read_text()
        with run.stage_running(n, "validate"):
            try:
                from t2r_core.generation import validate
            except ImportError:  # generation not installed: compile and probe in-process
                validate = self._probe
            report: ValidationReport = validate(code, spec, config=self.config)
            atomic_write_json(run.iter_dir(n) / "validation.json", report.to_dict())
            run.stage(n, "validate").update(_report_fields(report))
            if not report.valid:
                raise RewardCodeError(report.error_type or "runtime_error", report.message or "invalid reward")

    def _train(self, run: Run, n: int) -> None:
        training = run.data["training"]
        with run.stage_running(n, "train", trainer=training["trainer"], total_steps=training["total_steps"]):
            for seed in training["seeds"]:
                rec = run.seed_record(n, seed)
                if rec.get("state") == "done":
                    continue
                self._train_seed(run, n, seed)

    def _train_seed(self, run: Run, n: int, seed: int) -> None:
        from t2r_core.evaluation import CurveLog, Evaluator, truncate_curve
        spec, abstraction = self.task(run.task_id)
        training = run.data["training"]
        trainer = self.registry.trainer(training["trainer"]).factory()
        sd = run.seed_dir(n, seed)
        sd.mkdir(parents=True, exist_ok=True)
        ckpt_dir = sd / "checkpoints"
        rec = run.seed_record(n, seed)
        resume = rec.get("state") in ("running", "failed", "interrupted")
        # A resumed seed continues from its last checkpoint; later curve points are recomputed.
        ckpt_steps = _checkpoint_steps(ckpt_dir) if resume else None
        if ckpt_steps is None:
            for p in (sd / "curves.csv",):
                if p.exists():
                    p.unlink()
            if ckpt_dir.exists():
                shutil.rmtree(ckpt_dir)
            resume = False
        else:
            truncate_curve(sd / "curves.csv", ckpt_steps)
        make_env = self.env_factory(run, n)
        from t2r_core.feedback import TermRecorder  # per-term reward statistics per evaluation (terms.json)

        terms = TermRecorder(sd / "terms.json", keep_until=ckpt_steps if resume else None)
        eval_env = self.env_factory(run, n, capture_terms=True)
        evaluator = Evaluator(
            spec,
            abstraction,
            lambda: terms.wrap(eval_env(None)),
            episodes=int(training["eval_episodes"]),
            seed=seed,
            curve=CurveLog(sd / "curves.csv", tensorboard_dir=sd / "tb" / "eval"),
            log=self.log,
        )

        video_every = self.config.trainer.video_every
        render_env: list[Any] = []  # made on the first checkpoint video

        def evaluate(policy: Callable[[Any], Any], steps: int) -> EvalPoint:
            terms.start()
            point = evaluator(policy, steps)
            terms.record(int(steps))
            run.set_seed(n, seed, steps=int(steps), success_rate=point.success_rate)
            if video_every and steps > 0 and (steps // video_every > evaluate.last_video // video_every):
                evaluate.last_video = steps
                self._checkpoint_video(run, n, sd, policy, steps, render_env)
            return point

        evaluate.last_video = ckpt_steps or 0  # type: ignore[attr-defined]

        ctx = TrainContext(
            task=spec,
            seed=seed,
            total_steps=int(training["total_steps"]),
            hyperparams=dict(training["hyperparams"]),
            run_dir=sd,
            make_env=make_env,
            evaluate=evaluate,
            eval_every=int(training["eval_every"]),
            checkpoint_dir=ckpt_dir,
            checkpoint_every=int(training["checkpoint_every"]),
            resume=resume,
            progress=self.progress,
            log=self.log,
            device=self.config.trainer.device,
        )
        self.log(f"  training {training['trainer']} seed {seed} for {ctx.total_steps} steps"
                 + (f" (resuming at {ckpt_steps})" if resume else ""))
        run.set_seed(n, seed, state="running", started=time.strftime("%Y-%m-%dT%H:%M:%S"),
                     resumed_from=ckpt_steps)
        t0 = time.monotonic()
        try:
            result = trainer.train(ctx)
        except KeyboardInterrupt:
            run.set_seed(n, seed, state="interrupted")
            raise
        except BaseException as exc:
            run.set_seed(n, seed, state="failed", error=error_record(exc))
            raise
        finally:
            evaluator.close()
            for e in render_env:
                e.close()
        wall = time.monotonic() - t0 + float(rec.get("wall_time_s") or 0.0)
        final = evaluator.points[-1].success_rate if evaluator.points else None
        run.set_seed(
            n, seed, state="done", steps=result.steps, success_rate=final, wall_time_s=round(wall, 2),
            policy=str(Path(result.model_path).relative_to(run.path)) if result.model_path else None,
        )

    def _evaluate(self, run: Run, n: int) -> None:
        from t2r_core.evaluation import aggregate, plot_success, read_curve

        spec, _ = self.task(run.task_id)
        training = run.data["training"]
        with run.stage_running(n, "evaluate") as st:
            curves = [read_curve(run.seed_dir(n, s) / "curves.csv") for s in training["seeds"]]
            # the headline figure: a fresh evaluation of each final policy on more episodes than a curve point
            episodes = final_episodes(int(training["eval_episodes"]))
            finals = []
            trainer = self.registry.trainer(training["trainer"]).factory()
            if not hasattr(trainer, "load_policy"):  # the last curve point is all there is
                episodes = int(training["eval_episodes"])
                finals = [c[-1].success_rate for c in curves if c]
            for s in training["seeds"] if hasattr(trainer, "load_policy") else []:
                res = self._rollouts(run, n, s, episodes, seed_offset=FINAL_EVAL_OFFSET)
                finals.append(sum(res["successes"]) / len(res["successes"]))
                self.log(f"  seed {s}: final policy succeeded in {finals[-1]:.1%} of {episodes} episodes")
            st["episodes"] = episodes
            mean = sum(finals) / len(finals) if finals else None
            std = math.sqrt(sum((x - mean) ** 2 for x in finals) / len(finals)) if finals else None
            label = run.iteration(n)["reward_source"]
            label = {"generate": "generated reward", "file": "reward file"}.get(label, label + " reward")
            plot = plot_success({label: curves}, run.iter_dir(n) / "success.png",
                                title=f"{spec.id}: {run.iteration(n)['instruction'][:70]}")
            rows = aggregate(curves)
            st.update(success_rate=mean, success_std=std, seeds={str(s): f for s, f in zip(training["seeds"], finals)},
                      plot=str(plot.relative_to(run.path)), final_steps=rows[-1]["steps"] if rows else 0)
            run.save()
            if self.config.trainer.video and hasattr(trainer, "load_policy"):
                try:
                    video = self.record_video(run, n, seed=training["seeds"][0], episodes=3)
                    st["video"] = str(video.relative_to(run.path))
                except Exception as exc:  # a missing GL must not fail a finished training
                    st["video_error"] = f"{type(exc).__name__}: {exc}"
                    self.log(f"  no video: {st['video_error']}")
                run.save()

    def _report(self, run: Run, n: int) -> None:
        from t2r_core.report import write_report

        with run.stage_running(n, "report") as st:
            path = write_report(run)
            st["path"] = str(path.relative_to(run.path))

    def _try_report(self, run: Run) -> None:
        """After a failure: still write what can be shown."""
        try:
            from t2r_core.report import write_report

            write_report(run)
        except Exception:
            pass

    # --------------------------------------------------------------- helpers
    def _probe(self, code: str, spec: TaskSpec, *, config: Config) -> ValidationReport:
        """Fallback validation: compile the code and run it for a few random steps."""
        from t2r_core.wrapper import RewardWrapper, load_reward

        _, abstraction = self.task(spec.id)
        try:
            fn = load_reward(code, batched=spec.batched, call_timeout=config.validation.call_timeout,
                             abstraction=abstraction.describe(spec))
            env = RewardWrapper(abstraction.make_env(spec, seed=0), abstraction, fn)
            try:
                env.reset(seed=0)
                rewards = []
                for _ in range(config.validation.n_states):
                    _, r, term, trunc, _ = env.step(env.action_space.sample())
                    rewards.append(float(r))
                    if term or trunc:
                        env.reset()
            finally:
                env.close()
        except RewardCodeError as exc:
            return ValidationReport(False, exc.error_type, exc.reason, {k: v for k, v in exc.details.items()
                                                                        if isinstance(v, (str, int, float, list))})
        return ValidationReport(True, None, "compiled and ran on sampled steps",
                                {"reward_min": min(rewards), "reward_max": max(rewards), "probe": "in-process"})

    def reward_fn(self, run: Run, n: int, *, capture_terms: bool = False) -> Any:
        """A freshly compiled reward of iteration ``n`` (None for the oracle); ``capture_terms``: see rewardfn."""
        it = run.iteration(n)
        if it["reward_source"] == "oracle":
            return None
        from t2r_core.wrapper import load_reward

        spec, abstraction = self.task(run.task_id)
        code = (run.iter_dir(n) / "reward.py").read_text()
        if spec.id not in self._descriptions:
            self._descriptions[spec.id] = abstraction.describe(spec)
        return load_reward(code, batched=spec.batched, call_timeout=self.config.validation.call_timeout,
                           abstraction=self._descriptions[spec.id], capture_terms=capture_terms)

    def env_factory(self, run: Run, n: int, *, render_mode: str | None = None,
                    capture_terms: bool = False) -> Callable[..., Any]:
        """``make_env(seed)``: the task's env wrapped with iteration ``n``'s reward (one view per env)."""
        from t2r_core.wrapper import RewardWrapper

        spec, abstraction = self.task(run.task_id)

        def make_env(seed: int | None = None) -> Any:
            env = abstraction.make_env(spec, seed=seed, render_mode=render_mode)
            return RewardWrapper(env, abstraction, self.reward_fn(run, n, capture_terms=capture_terms))

        return make_env

    def policy(self, run: Run, n: int, seed: int) -> Callable[[Any], Any]:
        """The final policy of one seed."""
        trainer = self.registry.trainer(run.data["training"]["trainer"]).factory()
        if not hasattr(trainer, "load_policy"):
            raise RunError(f"trainer {trainer.name!r} cannot load saved policies (no load_policy)")
        return trainer.load_policy(run.seed_dir(n, seed), device=self.config.trainer.device)

    def record_video(self, run: Run, n: int, *, seed: int, episodes: int = 1, name: str = "rollout.mp4") -> Path:
        """An mp4 of seed ``seed``'s final policy: ``iter-N/<name>``, copied to the run root."""
        os.environ.setdefault("MUJOCO_GL", "egl")
        from t2r_core.evaluation import record_video

        spec, abstraction = self.task(run.task_id)
        env = self.env_factory(run, n, render_mode="rgb_array")(None)
        try:
            out = run.iter_dir(n) / name
            record_video(env, abstraction, self.policy(run, n, seed), out, episodes=episodes,
                         max_steps=spec.max_episode_steps)
        finally:
            env.close()
        shutil.copyfile(out, run.path / name)
        return out

    def _checkpoint_video(self, run: Run, n: int, seed_dir: Path, policy: Callable[[Any], Any], steps: int,
                          render_env: list[Any]) -> None:
        """A rollout video of the policy being trained: ``seed-S/videos/step-N.mp4``."""
        from t2r_core.evaluation import record_video

        os.environ.setdefault("MUJOCO_GL", "egl")
        spec, abstraction = self.task(run.task_id)
        try:
            if not render_env:
                render_env.append(self.env_factory(run, n, render_mode="rgb_array")(None))
            out = seed_dir / "videos" / f"step-{steps:09d}.mp4"
            record_video(render_env[0], abstraction, policy, out, max_steps=spec.max_episode_steps)
            self.log(f"  video at step {steps}: {out.relative_to(run.path)}")
        except Exception as exc:  # a missing GL must not stop training
            self.log(f"  no video at step {steps}: {type(exc).__name__}: {exc}")

    def _rollouts(self, run: Run, n: int, seed: int, episodes: int, *, seed_offset: int) -> dict[str, Any]:
        """``episodes`` deterministic episodes of one seed's final policy (fixed reset seeds)."""
        from t2r_core.evaluation import EVAL_SEED_BASE, run_episodes

        spec, abstraction = self.task(run.task_id)
        env = self.env_factory(run, n)(None)
        try:
            return run_episodes(env, abstraction, self.policy(run, n, seed), episodes,
                                seed=EVAL_SEED_BASE + seed_offset + 1000 * seed, max_steps=spec.max_episode_steps,
                                progress=self.progress)
        finally:
            env.close()

    def evaluate_run(self, ref: str, *, episodes: int | None = None, video: bool = False) -> dict[str, Any]:
        """Evaluate the final policies of a run's latest iteration afresh (``t2r eval``)."""
        run = self.store.open(ref)
        it = run.iteration()
        n = it["n"]
        episodes = episodes or int(run.data["training"]["eval_episodes"])
        per_seed = {}
        for seed in run.data["training"]["seeds"]:
            if not (run.seed_dir(n, seed) / "policy.zip").exists() and run.seed_record(n, seed).get("state") != "done":
                continue
            res = self._rollouts(run, n, seed, episodes, seed_offset=REEVAL_OFFSET)
            sr = sum(res["successes"]) / len(res["successes"])
            per_seed[str(seed)] = {
                "success_rate": sr,
                "mean_reward_return": sum(res["reward_returns"]) / episodes,
                "mean_env_return": sum(res["env_returns"]) / episodes,
                "episodes": episodes,
            }
            self.log(f"  seed {seed}: success {sr:.1%} over {episodes} episodes")
        if not per_seed:
            raise RunError(f"run {run.id} has no trained policy yet (state {run.state})")
        rates = [v["success_rate"] for v in per_seed.values()]
        mean = sum(rates) / len(rates)
        std = math.sqrt(sum((x - mean) ** 2 for x in rates) / len(rates))
        out: dict[str, Any] = {"success_rate": mean, "success_std": std, "episodes": episodes, "seeds": per_seed,
                               "at": time.strftime("%Y-%m-%dT%H:%M:%S")}
        if video:
            video = self.record_video(run, n, seed=int(next(iter(per_seed))), episodes=3)
            out["video"] = str(video.relative_to(run.path))
        with self._lock(run):
            run.reload()
            run.iteration(n).setdefault("evaluations", []).append(out)
            run.save()
            self._try_report(run)
        return out

    # ---------------------------------------------------------------- result
    def result(self, run: Run, n: int | None = None) -> RunResult:
        from t2r_core.evaluation import read_curve

        run.reload()
        it = run.iteration(n)
        n = it["n"]
        seeds = []
        for s in run.data["training"]["seeds"]:
            rec = run.seed_record(n, s)
            sd = run.seed_dir(n, s)
            seeds.append(SeedResult(seed=s, state=rec.get("state", "pending"), steps=int(rec.get("steps") or 0),
                                    success_rate=rec.get("success_rate"), curve=read_curve(sd / "curves.csv"), dir=sd,
                                    policy_path=(sd / "policy.zip") if (sd / "policy.zip").exists() else None))
        ev = it["stages"]["evaluate"]

        def p(rel: str | None) -> Path | None:
            return run.path / rel if rel else None

        report = run.path / "report.html"
        return RunResult(
            id=run.id, path=run.path, task_id=run.task_id, state=run.state, iteration=n,
            success_rate=ev.get("success_rate"), success_std=ev.get("success_std"), seeds=seeds,
            report_path=report if report.exists() else None, video_path=p(ev.get("video")),
            plot_path=p(ev.get("plot")),
            reward_path=(run.iter_dir(n) / "reward.py") if (run.iter_dir(n) / "reward.py").exists() else None,
            error=run.data.get("error"),
        )


FINAL_EVAL_OFFSET = 500  # reset seeds of the final evaluation: not those of the curve points
REEVAL_OFFSET = 700  # ... nor those of `t2r eval`


def final_episodes(eval_episodes: int) -> int:
    """Episodes of the final evaluation of each seed: at least 20, at least a curve point's."""
    return max(20, eval_episodes)


def _observation(run: Run, n: int) -> str:
    """What was seen in iteration ``n``, in words, for the next prompt."""
    ev = run.iteration(n)["stages"].get("evaluate", {})
    sr = ev.get("success_rate")
    steps = ev.get("final_steps")
    if sr is None:
        return f"Iteration {n} did not finish training."
    return f"After {steps} environment steps the policy trained on this reward succeeded in {sr:.0%} of episodes."


def _report_fields(report: ValidationReport) -> dict[str, Any]:
    return {"valid": report.valid, "error_type": report.error_type, "message": report.message}


def _checkpoint_steps(ckpt_dir: Path) -> int | None:
    import json

    p = ckpt_dir / "latest.json"
    if not p.exists():
        return None
    try:
        rec = json.loads(p.read_text())
    except json.JSONDecodeError:
        return None
    if not (ckpt_dir / rec.get("model", "")).exists():
        return None
    return int(rec["steps"])


def expert_code(spec: TaskSpec, abstraction: EnvAbstraction) -> str:
    """The adapter's expert reward for ``spec`` (``abstraction.examples()``)."""
    for ex in abstraction.examples():
        if ex.task_id == spec.id:
            return ex.code
    raise RunError(f"the {spec.family} adapter has no expert reward for {spec.id}")


def seeds_from(text: str | Sequence[int] | None) -> list[int] | None:
    """``"0,1,2"`` or ``"0-2"`` -> [0, 1, 2]."""
    if text is None:
        return None
    if not isinstance(text, str):
        return [int(s) for s in text]
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part[1:]:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    if not out:
        raise T2RError(f"no seeds in {text!r}")
    return out
