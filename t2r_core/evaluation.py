"""Evaluation: success rate by the task's own criterion, curves, plots, videos.

- :class:`Evaluator` runs ``M`` deterministic episodes of a policy on its own
  env (built once, reward-wrapped so both returns are measured). An episode
  succeeds when ``abstraction.success(env, info)`` is true at any step. Each
  call appends one :class:`~t2r_core.protocols.EvalPoint` to ``curves.csv``
  and to TensorBoard.
- :func:`read_curve`, :func:`aggregate` (mean ± std over seeds),
  :func:`plot_success` (PNG, matplotlib imported lazily, Agg backend).
- :func:`record_video`: an mp4 of a policy (imageio + imageio-ffmpeg).

The reward is never asked whether the task succeeded.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from t2r_core.protocols import EvalPoint, TaskSpec

__all__ = [
    "CURVE_FIELDS",
    "Evaluator",
    "CurveLog",
    "read_curve",
    "truncate_curve",
    "aggregate",
    "plot_success",
    "record_video",
    "run_episodes",
]

CURVE_FIELDS = ("steps", "success_rate", "mean_reward_return", "mean_env_return", "episodes")
Policy = Callable[[Any], Any]
EVAL_SEED_BASE = 1_000_003  # eval episodes never share reset seeds with training envs


def run_episodes(
    env: Any,
    abstraction: Any,
    policy: Policy,
    episodes: int,
    *,
    seed: int = 0,
    max_steps: int | None = None,
    progress: bool = False,
    frames: list[Any] | None = None,
    frame_stride: int = 1,
) -> dict[str, Any]:
    """Roll ``policy`` out for ``episodes`` episodes on ``env`` (a RewardWrapper).

    Returns ``{"successes": [bool], "reward_returns": [float], "env_returns": [float], "lengths": [int]}``.
    ``frames``, when given, collects ``env.render()`` after reset and every
    ``frame_stride``-th step.
    """
    inner = getattr(env, "env", env)  # the adapter's env: what success() was written for
    out: dict[str, list[Any]] = {"successes": [], "reward_returns": [], "env_returns": [], "lengths": []}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=episodes, desc="evaluating", unit="ep", leave=False)
    for ep in range(episodes):
        obs, _info = env.reset(seed=seed + ep)
        if frames is not None:
            frames.append(env.render())
        success = False
        r_ret = e_ret = 0.0
        t = 0
        while True:
            action = policy(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            r_ret += float(reward)
            e_ret += float(info.get("env_reward", reward))
            t += 1
            if not success and abstraction.success(inner, info):
                success = True
            if frames is not None and t % frame_stride == 0:
                frames.append(env.render())
            if terminated or truncated or (max_steps is not None and t >= max_steps):
                break
        out["successes"].append(bool(success))
        out["reward_returns"].append(r_ret)
        out["env_returns"].append(e_ret)
        out["lengths"].append(t)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return out


def _mean(xs: Sequence[float]) -> float:
    return float(sum(xs) / len(xs)) if xs else float("nan")


class CurveLog:
    """``curves.csv`` (appended and flushed per point) plus TensorBoard scalars."""

    def __init__(self, path: Path, *, tensorboard_dir: Path | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tb_dir = tensorboard_dir
        self._tb = None
        self._tb_failed = False

    def _writer(self):
        if self._tb is None and self._tb_dir is not None and not self._tb_failed:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except Exception:  # tensorboard is optional for the core
                self._tb_failed = True
                return None
            self._tb = SummaryWriter(str(self._tb_dir))
        return self._tb

    def append(self, point: EvalPoint) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(CURVE_FIELDS)
            w.writerow([point.steps, f"{point.success_rate:.6g}", f"{point.mean_reward_return:.6g}",
                        f"{point.mean_env_return:.6g}", point.episodes])
            f.flush()
            os.fsync(f.fileno())
        tb = self._writer()
        if tb is not None:
            tb.add_scalar("eval/success_rate", point.success_rate, point.steps)
            tb.add_scalar("eval/mean_reward_return", point.mean_reward_return, point.steps)
            tb.add_scalar("eval/mean_env_return", point.mean_env_return, point.steps)
            tb.flush()

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None


def read_curve(path: str | os.PathLike[str]) -> list[EvalPoint]:
    """The points of a ``curves.csv`` (empty if the file is missing)."""
    p = Path(path)
    if not p.exists():
        return []
    pts = []
    with p.open(newline="") as f:
        for row in csv.DictReader(f):
            try:
                pts.append(
                    EvalPoint(
                        steps=int(row["steps"]),
                        success_rate=float(row["success_rate"]),
                        mean_reward_return=float(row["mean_reward_return"]),
                        mean_env_return=float(row["mean_env_return"]),
                        episodes=int(row.get("episodes") or 0),
                    )
                )
            except (KeyError, TypeError, ValueError):
                continue  # a torn last line after a kill -9
    return pts


def truncate_curve(path: str | os.PathLike[str], max_steps: int) -> list[EvalPoint]:
    """Keep the points with ``steps <= max_steps`` (resume from a checkpoint at ``max_steps``)."""
    from t2r_core.runs import atomic_write_text

    pts = [p for p in read_curve(path) if p.steps <= max_steps]
    lines = [",".join(CURVE_FIELDS)]
    for p in pts:
        lines.append(f"{p.steps},{p.success_rate:.6g},{p.mean_reward_return:.6g},{p.mean_env_return:.6g},{p.episodes}")
    atomic_write_text(Path(path), "\n".join(lines) + "\n")
    return pts


class Evaluator:
    """``evaluator(policy, steps) -> EvalPoint``: the ``TrainContext.evaluate`` callable.

    ``make_env()`` builds the reward-wrapped evaluation env (once, on first
    use). Episodes reset with fixed seeds so successive points compare the
    same start states.
    """

    def __init__(
        self,
        task: TaskSpec,
        abstraction: Any,
        make_env: Callable[[], Any],
        *,
        episodes: int = 5,
        seed: int = 0,
        curve: CurveLog | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.task = task
        self.abstraction = abstraction
        self._make_env = make_env
        self.episodes = episodes
        self.seed = EVAL_SEED_BASE + 1000 * seed
        self.curve = curve
        self.log = log
        self.points: list[EvalPoint] = []
        self._env = None

    @property
    def env(self) -> Any:
        if self._env is None:
            self._env = self._make_env()
        return self._env

    def __call__(self, policy: Policy, steps: int) -> EvalPoint:
        res = run_episodes(self.env, self.abstraction, policy, self.episodes, seed=self.seed,
                           max_steps=self.task.max_episode_steps)
        point = EvalPoint(
            steps=int(steps),
            success_rate=_mean([1.0 if s else 0.0 for s in res["successes"]]),
            mean_reward_return=_mean(res["reward_returns"]),
            mean_env_return=_mean(res["env_returns"]),
            episodes=self.episodes,
        )
        self.points.append(point)
        if self.curve is not None:
            self.curve.append(point)
        if self.log is not None:
            self.log(
                f"  step {point.steps:>8d}  success {point.success_rate:6.1%}  "
                f"reward return {point.mean_reward_return:9.2f}  env return {point.mean_env_return:9.2f}"
            )
        return point

    def close(self) -> None:
        if self.curve is not None:
            self.curve.close()
        if self._env is not None:
            self._env.close()
            self._env = None


def aggregate(curves: Sequence[Sequence[EvalPoint]]) -> list[dict[str, float]]:
    """Mean ± std of success rate and returns over seeds, at the steps every seed has.

    A seed that has not reached a step yet does not pull the mean down; steps
    present in only some seeds are reported with ``n`` telling how many.
    """
    by_step: dict[int, list[EvalPoint]] = {}
    for c in curves:
        for p in c:
            by_step.setdefault(p.steps, []).append(p)
    rows = []
    for steps in sorted(by_step):
        pts = by_step[steps]
        row: dict[str, float] = {"steps": steps, "n": len(pts)}
        for key in ("success_rate", "mean_reward_return", "mean_env_return"):
            xs = [getattr(p, key) for p in pts]
            m = _mean(xs)
            row[key] = m
            row[key + "_std"] = math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs)) if len(xs) > 1 else 0.0
        rows.append(row)
    return rows


def plot_success(
    series: dict[str, Sequence[Sequence[EvalPoint]]],
    path: str | os.PathLike[str],
    *,
    title: str = "",
) -> Path:
    """Plot success rate vs env steps, one line (mean ± std band over seeds) per label."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    for label, curves in series.items():
        rows = aggregate(curves)
        if not rows:
            continue
        xs = [r["steps"] for r in rows]
        ys = [r["success_rate"] for r in rows]
        sd = [r["success_rate_std"] for r in rows]
        n = sum(1 for c in curves if c)
        (line,) = ax.plot(xs, ys, marker="o", markersize=3, label=f"{label} ({n} seed{'s' if n != 1 else ''})")
        if any(s > 0 for s in sd):
            ax.fill_between(xs, [y - s for y, s in zip(ys, sd)], [y + s for y, s in zip(ys, sd)],
                            color=line.get_color(), alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    if series:
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name("." + out.name + ".tmp.png")
    fig.savefig(tmp, format="png")
    plt.close(fig)
    os.replace(tmp, out)
    return out


def record_video(
    env: Any,
    abstraction: Any,
    policy: Policy,
    path: str | os.PathLike[str],
    *,
    episodes: int = 1,
    seed: int = EVAL_SEED_BASE,
    max_steps: int | None = None,
    fps: int | None = None,
) -> dict[str, Any]:
    """Record ``episodes`` rollouts of ``policy`` to an H.264 mp4 at ``path``.

    ``env`` must have been made with ``render_mode="rgb_array"``. Returns the
    rollout summary of :func:`run_episodes` plus ``frames`` and ``path``.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import imageio.v2 as imageio
    import numpy as np

    # real-time playback at ~30 fps: render every `stride`-th step of a fast simulator
    env_fps = float(env.metadata.get("render_fps", 30) or 30)
    stride = max(1, round(env_fps / 30)) if fps is None else 1
    if fps is None:
        fps = max(1, round(env_fps / stride))
    _lighten_rendering(env)
    frames: list[Any] = []
    res = run_episodes(env, abstraction, policy, episodes, seed=seed, max_steps=max_steps, frames=frames,
                       frame_stride=stride)
    frames = [f for f in frames if f is not None]
    if not frames:
        raise RuntimeError("the env rendered no frames (was it made with render_mode='rgb_array'?)")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name("." + out.stem + ".tmp" + out.suffix)
    # yuv420p + even dimensions: what browsers decode
    h, w = frames[0].shape[:2]
    h2, w2 = h - h % 2, w - w % 2
    writer = imageio.get_writer(
        str(tmp), fps=fps, codec="libx264", quality=7, pixelformat="yuv420p", macro_block_size=1,
        ffmpeg_log_level="error", output_params=["-movflags", "+faststart"],
    )
    try:
        for f in frames:
            writer.append_data(np.ascontiguousarray(np.asarray(f)[:h2, :w2, :3]))
    finally:
        writer.close()
    os.replace(tmp, out)
    res.update(frames=len(frames), path=str(out), fps=fps)
    return res


def _lighten_rendering(env: Any) -> None:
    """Cheaper offscreen frames for MuJoCo envs (software GL): smaller shadow map, no multisampling.

    Must run before the first ``render()``; other simulators are left alone.
    """
    model = getattr(getattr(env, "unwrapped", env), "model", None)
    quality = getattr(getattr(model, "vis", None), "quality", None)
    if quality is None:
        return
    try:
        quality.shadowsize = min(int(quality.shadowsize), 1024)
        quality.offsamples = 0
    except (AttributeError, TypeError, ValueError):
        pass


def point_dict(p: EvalPoint) -> dict[str, Any]:
    return asdict(p)
