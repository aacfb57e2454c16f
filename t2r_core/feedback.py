"""Refinement: human feedback, automatic reflection and several candidates per iteration.

The paper's third stage (DESIGN.md step 7) and past it:

- **Human feedback** (:func:`human_feedback`): the previous reward, what the
  user saw (``description``) and the feedback text go into the feedback prompt
  (``templates/feedback.md``); the next iteration ``iter-(N+1)`` is generated,
  repaired, trained, evaluated and reported with a diff against the previous
  reward. Earlier iterations are never touched.
- **Term statistics** (:class:`TermRecorder`): at every evaluation point the
  reward's named terms — the dict of a ``(float, dict)`` reward, or the scalar
  local variables of a plain-float reward (captured by
  ``compile_reward(..., capture_terms=True)`` on the evaluation env only) —
  are aggregated to mean/min/max over the evaluation's transitions and kept in
  ``iter-N/seed-S/terms.json``.
- **Automatic reflection** (:func:`describe_outcome`, :func:`auto_feedback_text`):
  with no human in the loop, the success curve, the per-term statistics over
  checkpoints and the terms that stayed constant are described to the LLM
  through the same feedback template (as Eureka does).
- **Candidates** (:func:`run_candidates`): ``K`` rewards per iteration, each
  validated and trained with the full step budget in ``iter-N/cand-J/``; the
  best by task success (ties: environment return) becomes ``iter-N/reward.py``
  and its seeds, plot and video become the iteration's; ``run.json`` records
  every candidate and the choice.
- :func:`refine`: several iterations in a row, automatic or with a callback
  that asks a person (``t2r run --interactive``).
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from t2r_core.runs import Run, atomic_write_json, error_record

__all__ = [
    "TermRecorder",
    "read_terms",
    "term_summary",
    "success_curve",
    "curve_text",
    "describe_outcome",
    "auto_feedback_text",
    "human_observation",
    "human_feedback",
    "auto_feedback",
    "refine",
    "run_candidates",
    "choose_best",
    "Asked",
]

TERMS_FILE = "terms.json"
CONSTANT_TOL = 1e-9


# ----------------------------------------------------------------------------- term statistics
class _Acc:
    __slots__ = ("n", "total", "lo", "hi")

    def __init__(self) -> None:
        self.n = 0
        self.total = 0.0
        self.lo = math.inf
        self.hi = -math.inf

    def add(self, x: float) -> None:
        self.n += 1
        self.total += x
        if x < self.lo:
            self.lo = x
        if x > self.hi:
            self.hi = x


@cache
def _stats_wrapper_cls() -> type:
    import gymnasium as gym

    class TermStatsWrapper(gym.Wrapper):
        """A gymnasium wrapper (outermost) that hands each step's ``info["reward_terms"]`` to a recorder.

        Trainer-agnostic: it only reads the info dict that
        :class:`~t2r_core.wrapper.RewardWrapper` fills in.
        """

        def __init__(self, env: Any, recorder: TermRecorder) -> None:
            super().__init__(env)
            self.recorder = recorder

        def step(self, action: Any):
            out = self.env.step(action)
            terms = out[4].get("reward_terms")
            if terms:
                self.recorder.add(terms)
            return out

    return TermStatsWrapper


class TermRecorder:
    """Collects per-term statistics during each evaluation and appends a row to ``terms.json``.

    ``keep_until``: on a resumed seed, rows after that step count are dropped
    (they are recomputed), as ``curves.csv`` is cut back.
    """

    def __init__(self, path: str | Path, *, keep_until: int | None = None) -> None:
        self.path = Path(path)
        self.rows: list[dict[str, Any]] = []
        if keep_until is not None:
            self.rows = [r for r in read_terms_file(self.path) if int(r.get("steps", 0)) <= keep_until]
            if self.path.exists():
                atomic_write_json(self.path, self.rows)
        elif self.path.exists():
            self.path.unlink()
        self._acc: dict[str, _Acc] = {}
        self.transitions = 0

    def wrap(self, env: Any) -> Any:
        """``env`` with the statistics wrapper outermost."""
        return _stats_wrapper_cls()(env, self)

    def start(self) -> None:
        """Forget what was collected (called before each evaluation)."""
        self._acc = {}
        self.transitions = 0

    def add(self, terms: Mapping[str, Any]) -> None:
        self.transitions += 1
        acc = self._acc
        for k, v in terms.items():
            try:
                x = float(v)
            except (TypeError, ValueError):  # a batched family's per-env vector: its mean
                try:
                    x = float(v.mean())
                except Exception:
                    continue
            if x - x != 0.0:
                continue
            a = acc.get(k)
            if a is None:
                a = acc[k] = _Acc()
            a.add(x)

    def record(self, steps: int) -> dict[str, Any] | None:
        """Append the row of the evaluation at ``steps`` (nothing if the reward gave no terms)."""
        if not self._acc:
            return None
        row = {
            "steps": int(steps),
            "transitions": self.transitions,
            "terms": {k: {"mean": a.total / a.n, "min": a.lo, "max": a.hi, "n": a.n} for k, a in self._acc.items()},
        }
        self.rows = [r for r in self.rows if int(r["steps"]) != int(steps)] + [row]
        atomic_write_json(self.path, self.rows)
        self.start()
        return row


def read_terms_file(path: str | Path) -> list[dict[str, Any]]:
    p = Path(path)
    if not p.exists():
        return []
    try:
        rows = json.loads(p.read_text())
    except (OSError, ValueError):
        return []
    return [r for r in rows if isinstance(r, dict) and "steps" in r and isinstance(r.get("terms"), dict)]


def read_terms(seed_dir: str | Path) -> list[dict[str, Any]]:
    """The rows of ``seed_dir/terms.json`` (one per evaluation point)."""
    return read_terms_file(Path(seed_dir) / TERMS_FILE)


def _iter_seed_dirs(run: Run, n: int) -> list[Path]:
    d = run.iter_dir(n)
    return sorted(p for p in d.glob("seed-*") if p.is_dir())


def term_summary(run: Run, n: int) -> dict[str, dict[str, Any]]:
    """Per term over the checkpoints of iteration ``n`` (mean over seeds at each step).

    ``{term: {"steps": [...], "means": [...], "max": , "mean": , "min": , "constant": bool}}``;
    ``max``/``min`` are the extremes over every evaluated transition, ``mean``
    the mean of the checkpoint means.
    """
    per_step: dict[str, dict[int, list[dict[str, float]]]] = {}
    for sd in _iter_seed_dirs(run, n):
        for row in read_terms(sd):
            for name, st in row["terms"].items():
                per_step.setdefault(name, {}).setdefault(int(row["steps"]), []).append(st)
    out: dict[str, dict[str, Any]] = {}
    for name, by_step in per_step.items():
        steps = sorted(by_step)
        means = [sum(s["mean"] for s in by_step[k]) / len(by_step[k]) for k in steps]
        lo = min(s["min"] for k in steps for s in by_step[k])
        hi = max(s["max"] for k in steps for s in by_step[k])
        out[name] = {
            "steps": steps,
            "means": means,
            "max": hi,
            "mean": sum(means) / len(means),
            "min": lo,
            "constant": (hi - lo) <= CONSTANT_TOL * max(1.0, abs(hi), abs(lo)),
        }
    return out


def success_curve(run: Run, n: int) -> list[tuple[int, float, float]]:
    """``[(steps, success_rate, env_return)]`` of iteration ``n``, mean over seeds."""
    from t2r_core.evaluation import aggregate, read_curve

    curves = [read_curve(sd / "curves.csv") for sd in _iter_seed_dirs(run, n)]
    return [(int(r["steps"]), float(r["success_rate"]), float(r["mean_env_return"]))
            for r in aggregate([c for c in curves if c])]


_BARS = "▁▂▃▄▅▆▇█"


def curve_text(points: Sequence[tuple[int, float, float]] | Sequence[tuple[int, float]], *, width: int = 40) -> str:
    """A one-line text rendering of a success curve: ``0..4096 steps ▁▁▃▆█ 0% -> 60% (max 60%)``."""
    pts = [(int(p[0]), float(p[1])) for p in points]
    if not pts:
        return "(no evaluation points)"
    if len(pts) > width:  # keep the first, the last and evenly spaced points between
        idx = sorted({round(i * (len(pts) - 1) / (width - 1)) for i in range(width)})
        pts = [pts[i] for i in idx]
    bars = "".join(_BARS[min(len(_BARS) - 1, int(round(sr * (len(_BARS) - 1))))] for _, sr in pts)
    best = max(sr for _, sr in pts)
    return (f"{pts[0][0]}..{pts[-1][0]} steps {bars} {pts[0][1]:.0%} -> {pts[-1][1]:.0%} "
            f"(max {best:.0%}, {len(pts)} points)")


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) < 1e4 else f"{x:.3e}"


def describe_outcome(run: Run, n: int, *, max_points: int = 10) -> str:
    """What training on iteration ``n``'s reward produced, for the next prompt (automatic reflection)."""
    it = run.iteration(n)
    ev = it["stages"].get("evaluate", {})
    lines: list[str] = []
    sr = ev.get("success_rate")
    if sr is None:
        lines.append(f"Iteration {n} did not finish training (state {it['stages'].get('train', {}).get('state')}).")
    else:
        lines.append(f"After {ev.get('final_steps')} environment steps per seed, the final policy succeeded in "
                     f"{sr:.0%} of {ev.get('episodes')} evaluation episodes (the task's own success criterion, "
                     "not the reward).")
    curve = success_curve(run, n)
    if curve:
        shown = curve if len(curve) <= max_points else [curve[round(i * (len(curve) - 1) / (max_points - 1))]
                                                        for i in range(max_points)]
        lines.append("Success rate during training (steps: success, environment return): "
                     + "; ".join(f"{s}: {r:.0%}, {e:.1f}" for s, r, e in shown) + ".")
    terms = term_summary(run, n)
    if terms:
        lines.append("We tracked every term of the reward (the values your code computed) during the evaluation "
                     "episodes at each checkpoint; per term: its mean at each checkpoint, then the Max and Min over "
                     "all evaluated steps and the Mean over the checkpoints:")
        for name, t in terms.items():
            means = t["means"]
            if len(means) > max_points:
                means = [means[round(i * (len(means) - 1) / (max_points - 1))] for i in range(max_points)]
            lines.append(f"- {name}: [{', '.join(_fmt(m) for m in means)}], Max: {_fmt(t['max'])}, "
                         f"Mean: {_fmt(t['mean'])}, Min: {_fmt(t['min'])}"
                         + (" (constant: it never changed)" if t["constant"] else ""))
        const = [k for k, t in terms.items() if t["constant"]]
        if const:
            lines.append(f"Terms that stayed constant over training: {', '.join(const)}.")
    else:
        lines.append("No per-term statistics were recorded (the reward exposed no named or scalar terms).")
    return "\n".join(lines)


def auto_feedback_text(run: Run, n: int) -> str:
    """The automatic feedback (Eureka-style reflection tips) for iteration ``n``."""
    ev = run.iteration(n)["stages"].get("evaluate", {})
    sr = ev.get("success_rate")
    terms = term_summary(run, n)
    tips: list[str] = ["(Automatic analysis; no person watched this iteration.)"]
    if sr is None:
        tips.append("Training did not finish; make the reward well-defined and finite in every state.")
    elif sr < 0.05:
        tips.append("The policy almost never succeeds: the reward does not lead to the goal. Rewrite the main "
                    "(task) term so that progress towards the instruction is rewarded directly and densely.")
    elif sr < 0.8:
        tips.append(f"The policy succeeds in {sr:.0%} of episodes: keep what works, strengthen the terms that "
                    "drive the missing part of the task.")
    else:
        tips.append(f"The policy succeeds in {sr:.0%} of episodes: refine the reward only where it can get better "
                    "(stability, efficiency).")
    const = [k for k, t in terms.items() if t["constant"]]
    if const:
        tips.append(f"The terms {', '.join(const)} stayed constant, so they cannot guide learning: rescale, "
                    "reformulate or remove them.")
    if len(terms) > 1:
        spans = {k: max(abs(t["max"]), abs(t["min"])) for k, t in terms.items() if not t["constant"]}
        if spans:
            big = max(spans, key=spans.get)
            small = [k for k, v in spans.items() if v > 0 and spans[big] / v > 100]
            if small:
                tips.append(f"The magnitude of {big} is over 100 times that of {', '.join(small)}; rescale the terms "
                            "so that each one matters.")
    tips.append("Analyse each term's values above and write an improved reward.")
    return " ".join(tips)


def human_observation(run: Run, n: int, description: str | None) -> str | None:
    """The prompt's 'what we saw' for human feedback: the user's description plus the measured outcome."""
    if not description:
        return None
    from t2r_core.pipeline import _observation

    return f"{description.strip()}\n(Measured: {_observation(run, n)})"


# ----------------------------------------------------------------------------- candidates
class CandidateRun(Run):
    """One candidate of an iteration, stored in ``iter-N/cand-J/`` with its own ``candidate.json``.

    It looks like a one-iteration run whose iteration directory is the
    candidate directory, so the pipeline's train and evaluate stages work on it
    unchanged.
    """

    def save(self) -> None:
        atomic_write_json(self.path / "candidate.json", self.data)

    def reload(self) -> CandidateRun:
        self.data = json.loads((self.path / "candidate.json").read_text())
        return self

    def iter_dir(self, n: int) -> Path:
        return self.path


def _candidate(run: Run, n: int, j: int) -> CandidateRun:
    from t2r_core.runs import STAGES

    path = run.iter_dir(n) / f"cand-{j}"
    path.mkdir(parents=True, exist_ok=True)
    f = path / "candidate.json"
    if f.exists():
        return CandidateRun(path, json.loads(f.read_text()))
    it = run.iteration(n)
    data = {
        "id": f"{run.id}/iter-{n}/cand-{j}",
        "kind": "candidate",
        "task": run.task_id,
        "state": "pending",
        "error": None,
        "config": run.data["config"],
        "training": run.data["training"],
        "iterations": [{"n": 1, "dir": ".", "reward_source": "generate", "instruction": it["instruction"],
                        "stages": {s: {"state": "pending"} for s in STAGES}, "seeds": {}}],
    }
    c = CandidateRun(path, data)
    c.save()
    return c


def choose_best(records: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The trained candidate with the highest success rate; ties by the environment return."""
    ok = [r for r in records if r.get("state") == "done" and r.get("success_rate") is not None]
    if not ok:
        return None

    def key(r: Mapping[str, Any]) -> tuple[float, float, int]:
        env = r.get("env_return")
        return (float(r["success_rate"]), float(env) if env is not None else -math.inf, -int(r["j"]))

    return max(ok, key=key)


def _feedback_for(run: Run, n: int) -> Any:
    it = run.iteration(n)
    if not it.get("previous"):
        return None
    from t2r_core.generation import Feedback
    from t2r_core.pipeline import _observation

    prev_n = it["previous"]
    return Feedback(
        previous_code=(run.iter_dir(prev_n) / "reward.py").read_text(),
        description=it.get("observation") or _observation(run, prev_n),
        text=it.get("feedback") or "",
    )


def _env_return(c: CandidateRun) -> float | None:
    from t2r_core.evaluation import read_curve

    finals = [cv[-1].mean_env_return for cv in (read_curve(sd / "curves.csv") for sd in sorted(c.path.glob("seed-*")))
              if cv]
    return sum(finals) / len(finals) if finals else None


def run_candidates(pipe: Any, run: Run, n: int) -> None:
    """Generate, validate, train and evaluate ``K`` candidates of iteration ``n``; keep the best.

    Called by the pipeline's generate stage when the iteration asks for
    ``candidates > 1``. Resumable: finished candidates are kept, an unfinished
    one continues where it stopped. Fills in the iteration's generate,
    validate, train and evaluate stages from the winner.
    """
    k = int(run.iteration(n).get("candidates") or 1)
    # the generate stage is done only when a winner is chosen: a resume re-enters here and continues
    with run.stage_running(n, "generate", llm=pipe.config.llm.model, candidates=k):
        _run_candidates(pipe, run, n, k)


def _run_candidates(pipe: Any, run: Run, n: int, k: int) -> None:
    from t2r_core.errors import RunError
    from t2r_core.generation import generate, make_backend
    from t2r_core.pipeline import Pipeline, _report_fields

    it = run.iteration(n)
    spec, _ = pipe.task(run.task_id)
    feedback = _feedback_for(run, n)
    records: list[dict[str, Any]] = list(it.get("candidate_results") or [])
    by_j = {int(r["j"]): r for r in records}

    def save_records() -> None:
        it["candidate_results"] = [by_j[j] for j in sorted(by_j)]
        run.save()

    backend = getattr(pipe, "backend", None)
    # 1. generation (+ validation) of every candidate
    codes: dict[int, str] = {}
    for j in range(1, k + 1):
        c = _candidate(run, n, j)
        rec = by_j.setdefault(j, {"j": j, "dir": f"iter-{n}/cand-{j}", "state": "pending"})
        if (c.path / "reward.py").exists() and rec.get("valid") is not None:  # generated before a resume
            if rec.get("valid") and rec.get("state") != "duplicate":
                codes[j] = (c.path / "reward.py").read_text()
            continue
        if backend is None:
            backend = make_backend(pipe.config)
            pipe.backend = backend  # later candidates and iterations continue the same session
        pipe.log(f"[{run.id}] iter-{n}: candidate {j} of {k}: generate")
        kwargs: dict[str, Any] = {"config": pipe.config, "instruction": it["instruction"], "out_dir": c.path,
                                  "log": pipe.log, "backend": backend}
        if feedback is not None:
            kwargs["feedback"] = feedback
        try:
            res = generate(spec, **kwargs)
        except Exception as exc:  # one candidate's LLM failure is recorded; the others go on
            rec.update(state="failed", valid=False, error=error_record(exc))
            c.set_stage(1, "generate", "failed", error=error_record(exc))
            save_records()
            continue
        c.set_stage(1, "generate", "done", rounds=len(res.rounds), backend=str(res.backend), note=res.note)
        valid = res.candidate is not None and res.report.valid
        rec.update(valid=valid, rounds=len(res.rounds), error_type=res.report.error_type,
                   message=res.report.message)
        c.set_stage(1, "validate", "done" if valid else "failed", **_report_fields(res.report))
        if valid:
            code = res.candidate.code
            dup = next((i for i, other in codes.items() if other.strip() == code.strip()), None)
            if dup is not None:
                rec.update(state="duplicate", duplicate_of=dup)
                pipe.log(f"  candidate {j} is the same code as candidate {dup}: not trained again")
            else:
                codes[j] = code
        else:
            rec["state"] = "invalid"
        save_records()
    run.stage(n, "generate")["valid"] = sum(1 for r in by_j.values() if r.get("valid"))
    run.save()
    if not codes:
        raise RunError(f"none of the {k} candidates of iteration {n} produced a valid reward")

    # 2. training and evaluation of each valid candidate (no video: only the winner gets one)
    cfg = pipe.config.model_copy(deep=True)
    cfg.trainer.video = False
    cpipe = Pipeline(cfg, log=pipe.log, progress=pipe.progress, registry=pipe.registry)
    cpipe._descriptions = pipe._descriptions
    training = run.data["training"]
    with run.stage_running(n, "train", trainer=training["trainer"], total_steps=training["total_steps"],
                           candidates=k):
        for j in sorted(codes):
            rec = by_j[j]
            if rec.get("state") in ("done", "failed"):  # kept from before a resume (a failure is deterministic)
                continue
            c = _candidate(run, n, j)
            try:
                for stage, fn in (("train", cpipe._train), ("evaluate", cpipe._evaluate)):
                    if c.stage(1, stage)["state"] == "done":
                        continue
                    pipe.log(f"[{run.id}] iter-{n}: candidate {j}: {stage}")
                    fn(c, 1)
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # a candidate whose reward breaks training loses; the others go on
                rec.update(state="failed", error=error_record(exc))
                pipe.log(f"  candidate {j} failed: {exc}")
                save_records()
                continue
            c.reload()
            ev = c.stage(1, "evaluate")
            rec.update(state="done", success_rate=ev.get("success_rate"), success_std=ev.get("success_std"),
                       env_return=_env_return(c), final_steps=ev.get("final_steps"))
            pipe.log(f"  candidate {j}: success {rec['success_rate']:.1%}, env return {rec['env_return']}")
            save_records()
        best = choose_best(list(by_j.values()))
        if best is None:
            raise RunError(f"no candidate of iteration {n} finished training")
        j = int(best["j"])
        it["chosen"] = j
        save_records()
        _adopt(run, n, _candidate(run, n, j))
    pipe.log(f"[{run.id}] iter-{n}: kept candidate {j} of {k} (success {best['success_rate']:.1%})")

    # 3. the iteration's own evaluate stage: the winner's, plus its video
    c = _candidate(run, n, j)
    cev = dict(c.stage(1, "evaluate"))
    fields = {key: v for key, v in cev.items() if key not in ("state", "started", "finished", "at", "plot")}
    if (run.iter_dir(n) / "success.png").exists():
        fields["plot"] = f"iter-{n}/success.png"
    fields["chosen"] = j
    run.set_stage(n, "evaluate", "done", **fields)
    trainer = pipe.registry.trainer(training["trainer"]).factory()
    if pipe.config.trainer.video and hasattr(trainer, "load_policy"):
        ev = run.stage(n, "evaluate")
        try:
            video = pipe.record_video(run, n, seed=training["seeds"][0], episodes=3)
            ev["video"] = str(video.relative_to(run.path))
        except Exception as exc:  # a missing GL must not fail a finished training
            ev["video_error"] = f"{type(exc).__name__}: {exc}"
        run.save()


def _adopt(run: Run, n: int, c: CandidateRun) -> None:
    """Copy the winner's files and records into ``iter-N/`` (checkpoints stay in the candidate)."""
    d = run.iter_dir(n)
    for name in ("reward.py", "validation.json", "prompt.md", "reply.md", "transcript.jsonl", "success.png"):
        if (c.path / name).exists():
            shutil.copyfile(c.path / name, d / name)
    for sd in sorted(c.path.glob("seed-*")):
        dst = d / sd.name
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(sd, dst, ignore=shutil.ignore_patterns("checkpoints"))
    it = run.iteration(n)
    cit = c.iteration(1)
    for seed, rec in cit.get("seeds", {}).items():
        rec = dict(rec)
        if rec.get("policy"):
            rec["policy"] = f"iter-{n}/{rec['policy']}"
        it.setdefault("seeds", {})[seed] = rec
    val = cit["stages"].get("validate", {})
    it["stages"]["validate"].update({k: v for k, v in val.items() if k in ("valid", "error_type", "message")})
    it["stages"]["validate"]["state"] = "done"
    it["stages"]["generate"]["chosen"] = int(c.path.name.split("-")[1])
    run.save()


# ----------------------------------------------------------------------------- iterations
def human_feedback(pipe: Any, ref: str, text: str, *, description: str | None = None, candidates: int = 1,
                   reward_code: str | None = None) -> Any:
    """Append ``iter-(N+1)`` from a person's feedback (and optional description of what they saw); run it."""
    run = pipe.store.open(ref)
    prev = run.iteration()["n"]
    obs = human_observation(run, prev, description)
    return pipe.add_iteration(str(run.path), feedback=text, reward_code=reward_code, observation=obs,
                              description=description, candidates=candidates)


def auto_feedback(pipe: Any, ref: str, *, candidates: int = 1) -> Any:
    """Append ``iter-(N+1)`` from automatic reflection on iteration N's training outcome; run it."""
    run = pipe.store.open(ref)
    prev = run.iteration()["n"]
    return pipe.add_iteration(str(run.path), feedback=auto_feedback_text(run, prev),
                              observation=describe_outcome(run, prev), candidates=candidates, automatic=True)


@dataclass
class Asked:
    """What a person answered after an iteration (``text`` empty: stop)."""

    text: str
    description: str | None = None


def refine(
    pipe: Any,
    ref: str,
    *,
    iterations: int,
    auto: bool = True,
    candidates: int = 1,
    ask: Callable[[Any], Asked | None] | None = None,
    on_result: Callable[[Any], None] | None = None,
) -> Any:
    """Up to ``iterations`` further iterations of a finished run.

    With ``ask`` (a callback receiving the last :class:`RunResult`) a person
    answers; an empty answer (or None) ends the loop. Otherwise, with ``auto``,
    each iteration reflects automatically on the previous one.
    """
    res = pipe.result(pipe.store.open(ref))
    for _ in range(iterations):
        if ask is not None:
            answer = ask(res)
            if answer is None or not answer.text.strip():
                break
            res = human_feedback(pipe, ref, answer.text.strip(), description=answer.description,
                                 candidates=candidates)
        elif auto:
            res = auto_feedback(pipe, ref, candidates=candidates)
        else:
            break
        if on_result is not None:
            on_result(res)
    return res


def iteration_lines(res: Any) -> list[str]:
    """What the interactive loop shows after an iteration: success rate, curve, video and report paths."""
    lines = [f"iteration {res.iteration}: {res.summary()}"]
    from t2r_core.runs import RunStore

    run = RunStore(res.path.parent).open(str(res.path))
    lines.append("success curve: " + curve_text(success_curve(run, res.iteration)))
    cands = run.iteration(res.iteration).get("candidate_results")
    if cands:
        lines.append("candidates: " + "; ".join(
            f"{r['j']}: {r.get('state')}" + (f" {r['success_rate']:.0%}" if r.get("success_rate") is not None else "")
            for r in cands) + f" (kept {run.iteration(res.iteration).get('chosen')})")
    if res.video_path is not None:
        lines.append(f"video: {res.video_path}")
    if res.plot_path is not None:
        lines.append(f"plot: {res.plot_path}")
    if res.report_path is not None:
        lines.append(f"report: {res.report_path}")
    if res.reward_path is not None:
        lines.append(f"reward: {res.reward_path}")
    return lines


# ----------------------------------------------------------------------------- report
def refinement_html(run: Run, it: Mapping[str, Any]) -> str:
    """The report's refinement parts of one iteration: what was seen, candidates, per-term statistics."""
    import html

    def e(x: Any) -> str:
        return html.escape("" if x is None else str(x))

    n = it["n"]
    parts: list[str] = []
    if it.get("description"):
        parts.append(f"<p><b>What was seen:</b> {e(it['description'])}</p>")
    if it.get("automatic") and it.get("observation"):
        parts.append("<details><summary><b>Automatic feedback</b>: what the LLM was told about the previous "
                     f"iteration</summary><pre class='light'>{e(it['observation'])}</pre></details>")
    cands = it.get("candidate_results") or []
    if cands:
        rows = []
        for r in cands:
            chosen = " ✔ kept" if it.get("chosen") == r.get("j") else ""
            sr = "n/a" if r.get("success_rate") is None else f"{float(r['success_rate']):.1%}"
            env = "" if r.get("env_return") is None else f"{float(r['env_return']):.1f}"
            note = r.get("message") if r.get("state") == "invalid" else ""
            if r.get("state") == "failed":
                note = (r.get("error") or {}).get("message", "")
            if r.get("state") == "duplicate":
                note = f"same code as candidate {r.get('duplicate_of')}"
            rows.append(f"<tr><td><a href='{e(r.get('dir'))}/reward.py'>{e(r.get('j'))}</a>{chosen}</td>"
                        f"<td>{e(r.get('state'))}</td><td>{sr}</td><td>{env}</td><td>{e(note)}</td></tr>")
        parts.append(f"<h3>Candidates ({len(cands)})</h3><p>Each candidate was trained with the full budget; the "
                     "best by task success (ties: environment return) is this iteration's reward.</p>"
                     "<table><tr><th>candidate</th><th>state</th><th>success</th><th>env return</th><th>note</th>"
                     f"</tr>{''.join(rows)}</table>")
    terms = term_summary(run, n)
    if terms:
        rows = "".join(
            f"<tr><td>{e(k)}</td><td>{_fmt(t['max'])}</td><td>{_fmt(t['mean'])}</td><td>{_fmt(t['min'])}</td>"
            f"<td>{'yes' if t['constant'] else ''}</td><td>{e(', '.join(_fmt(m) for m in t['means'][-8:]))}</td></tr>"
            for k, t in terms.items()
        )
        parts.append("<details><summary><b>Reward terms</b> (per evaluation checkpoint, mean over seeds)</summary>"
                     "<table><tr><th>term</th><th>max</th><th>mean</th><th>min</th><th>constant</th>"
                     f"<th>means at the last checkpoints</th></tr>{rows}</table></details>")
    return "\n".join(parts)
