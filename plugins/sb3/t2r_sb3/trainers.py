"""``sb3-ppo`` and ``sb3-sac``: stable-baselines3 with a generated reward.

Read top to bottom, this is the whole training loop of one seed:

1. resolve hyper-parameters: the algorithm's own defaults < the task's
   ``trainer_defaults[name]`` (the paper's tables) < ``config.trainer.hyperparams``;
   an unknown name is a :class:`~t2r_core.errors.ConfigError`;
2. build ``n_envs`` reward-wrapped envs in a ``DummyVecEnv`` (``ctx.make_env``);
3. build the model, or load it from the last checkpoint when resuming;
4. ``model.learn`` with one callback that evaluates every ``eval_every``
   steps (``ctx.evaluate``: the task's success criterion) and checkpoints
   every ``checkpoint_every`` steps (model, SAC replay buffer, VecNormalize
   statistics), plus a tqdm progress bar and the caller's callbacks;
5. save ``policy.zip`` and return a :class:`~t2r_core.protocols.TrainResult`.

SB3 callbacks (``ctx.callbacks``) are the extension point. Nothing at module
level imports torch or stable-baselines3.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from t2r_core.errors import ConfigError
from t2r_core.protocols import TaskSpec, TrainContext, TrainResult

__all__ = ["SB3Trainer", "resolve_hyperparams", "ALGOS", "EXTRA_KEYS", "CORE_KEYS"]

ALGOS = {"sb3-ppo": "PPO", "sb3-sac": "SAC"}

# Keys the core consumes (or that only document the table): accepted, not passed to SB3.
CORE_KEYS = {"total_steps", "max_episode_steps", "eval_every", "checkpoint_every", "eval_episodes", "rollout_steps"}
# Keys this trainer interprets itself.
EXTRA_KEYS = {
    "n_envs": "parallel envs in the DummyVecEnv",
    "vec_env": "'dummy' (default) or 'subproc'",
    "policy": "SB3 policy class name (default MlpPolicy)",
    "net_arch": "hidden layer sizes, e.g. [256, 256], or {pi: [...], vf/qf: [...]}",
    "activation_fn": "tanh, relu, elu or leaky_relu",
    "log_std_init": "initial log std of the Gaussian policy",
    "ortho_init": "orthogonal initialisation (PPO)",
    "normalize": "VecNormalize the observations (bool)",
    "normalize_reward": "VecNormalize the rewards too (bool)",
}
# SB3 constructor arguments the trainer sets itself.
_OWNED = {"self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model", "policy_kwargs"}

# stable-baselines3's own defaults, used where the task gives none
_BASE_DEFAULTS: dict[str, dict[str, Any]] = {
    "sb3-ppo": {"n_envs": 1},
    "sb3-sac": {"n_envs": 1, "buffer_size": 300_000, "learning_starts": 1000},
}


def _algo_class(name: str) -> Any:
    import stable_baselines3

    return getattr(stable_baselines3, ALGOS[name])


def _algo_params(name: str) -> set[str]:
    return set(inspect.signature(_algo_class(name).__init__).parameters) - _OWNED


def resolve_hyperparams(name: str, task_defaults: Mapping[str, Any] | None, overrides: Mapping[str, Any] | None) -> dict:
    """Merge defaults < task table < overrides and reject unknown names.

    When ``n_envs`` is overridden but ``n_steps`` is not, PPO's ``n_steps``
    is recomputed from the table's ``rollout_steps`` so an update still sees
    the same number of transitions.
    """
    overrides = dict(overrides or {})
    hp: dict[str, Any] = {**_BASE_DEFAULTS[name], **dict(task_defaults or {}), **overrides}
    allowed = _algo_params(name) | set(EXTRA_KEYS) | CORE_KEYS
    unknown = sorted(set(hp) - allowed)
    if unknown:
        from t2r_core.errors import closest

        parts = []
        for k in unknown:
            hint = closest(k, allowed)
            parts.append(f"{k!r}" + (f" (did you mean {', '.join(map(repr, hint))}?)" if hint else ""))
        raise ConfigError(
            f"unknown hyper-parameter{'s' if len(unknown) > 1 else ''} for {name}: {', '.join(parts)}; "
            f"allowed: {', '.join(sorted(allowed))}",
            trainer=name,
            unknown=unknown,
        )
    if name == "sb3-ppo" and "n_envs" in overrides and "n_steps" not in overrides and hp.get("rollout_steps"):
        hp["n_steps"] = max(1, int(hp["rollout_steps"]) // int(hp["n_envs"]))
    if int(hp.get("n_envs", 1)) < 1:
        raise ConfigError(f"{name}: n_envs must be >= 1 (got {hp['n_envs']!r})")
    return hp


def _activation(name: str) -> Any:
    import torch.nn as nn

    table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
    try:
        return table[str(name).lower()]
    except KeyError:
        raise ConfigError(f"activation_fn must be one of {', '.join(table)} (got {name!r})") from None


def _schedule(value: Any) -> Any:
    """``"lin_3e-4"`` -> a linear schedule from 3e-4 to 0 (rl-zoo notation); numbers pass through."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def _split(name: str, hp: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(SB3 kwargs, policy kwargs, trainer extras)."""
    algo_kwargs: dict[str, Any] = {}
    policy_kwargs: dict[str, Any] = {}
    extras: dict[str, Any] = {}
    for k, v in hp.items():
        if k in CORE_KEYS:
            continue
        if k == "net_arch":
            policy_kwargs["net_arch"] = dict(v) if isinstance(v, Mapping) else list(v)
        elif k == "activation_fn":
            policy_kwargs["activation_fn"] = _activation(v)
        elif k in ("log_std_init", "ortho_init"):
            policy_kwargs[k] = v
        elif k in EXTRA_KEYS:
            extras[k] = v
        elif k in ("learning_rate", "clip_range"):
            algo_kwargs[k] = _schedule(v)
        elif k == "train_freq" and isinstance(v, list):
            algo_kwargs[k] = tuple(v)
        else:
            algo_kwargs[k] = v
    return algo_kwargs, policy_kwargs, extras


# ---------------------------------------------------------------- checkpoints
class Checkpoints:
    """``checkpoints/step-N.*`` files and a ``latest.json`` pointer written last.

    A checkpoint counts only once ``latest.json`` names it, so a process
    killed while saving leaves the previous checkpoint in charge. The newest
    ``keep`` checkpoints are kept.
    """

    def __init__(self, directory: Path, keep: int = 2) -> None:
        self.dir = Path(directory)
        self.keep = keep

    def latest(self) -> dict[str, Any] | None:
        p = self.dir / "latest.json"
        if not p.exists():
            return None
        try:
            rec = json.loads(p.read_text())
        except json.JSONDecodeError:
            return None
        if not (self.dir / rec["model"]).exists():
            return None
        return rec

    def save(self, model: Any, steps: int, *, replay: bool, vecnorm: Any = None,
             saved_model: Path | None = None) -> dict[str, Any]:
        """Save a checkpoint; ``saved_model`` is a zip of this very model already written (copied, not re-saved)."""
        import shutil

        from t2r_core.runs import atomic_write_json

        self.dir.mkdir(parents=True, exist_ok=True)
        stem = f"step-{steps:09d}"
        rec: dict[str, Any] = {"steps": int(steps), "model": stem + ".zip", "time": time.time()}
        if saved_model is not None:
            shutil.copyfile(saved_model, self.dir / rec["model"])
        else:
            model.save(self.dir / rec["model"])
        if replay:
            rec["replay_buffer"] = stem + ".replay.pkl"
            model.save_replay_buffer(self.dir / rec["replay_buffer"])
        if vecnorm is not None:
            rec["vecnormalize"] = stem + ".vecnorm.pkl"
            vecnorm.save(str(self.dir / rec["vecnormalize"]))
        atomic_write_json(self.dir / "latest.json", rec)
        self._prune()
        return rec

    def _prune(self) -> None:
        stems = sorted({p.name.split(".")[0] for p in self.dir.glob("step-*")})
        for stem in stems[: -self.keep] if self.keep > 0 else []:
            for p in self.dir.glob(stem + ".*"):
                try:
                    p.unlink()
                except OSError:
                    pass


# ------------------------------------------------------------------ callbacks
def _eval_and_checkpoint_callback(
    ctx: TrainContext, policy_fn: Callable[[Any], Any], save: Callable[[int], None], last_eval: int, last_ckpt: int
) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class EvalAndCheckpoint(BaseCallback):
        """Every ``eval_every`` steps: ``ctx.evaluate``; every ``checkpoint_every``: save everything.

        Both happen at the start of a rollout, i.e. right after the gradient
        update that followed the last collected steps, so the policy that is
        evaluated and saved is the one trained on exactly ``num_timesteps``.
        """

        def __init__(self) -> None:
            super().__init__()
            self.last_eval = last_eval
            self.last_ckpt = last_ckpt

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            t = self.num_timesteps
            if ctx.eval_every and t // ctx.eval_every > self.last_eval // ctx.eval_every:
                ctx.evaluate(policy_fn, t)
                self.last_eval = t
            if ctx.checkpoint_every and t // ctx.checkpoint_every > self.last_ckpt // ctx.checkpoint_every:
                save(t)
                self.last_ckpt = t

    return EvalAndCheckpoint()


def _progress_callback(total: int, initial: int, desc: str) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        """A tqdm bar over environment steps."""

        def _on_training_start(self) -> None:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=desc, unit="step", dynamic_ncols=True, leave=False)

        def _on_step(self) -> bool:
            self.bar.update(self.num_timesteps - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return Progress()


# -------------------------------------------------------------------- trainer
class SB3Trainer:
    """One stable-baselines3 algorithm behind the :class:`~t2r_core.protocols.Trainer` protocol."""

    def __init__(self, name: str) -> None:
        if name not in ALGOS:
            raise ValueError(f"unknown SB3 trainer {name!r}; known: {', '.join(ALGOS)}")
        self.name = name
        self.off_policy = name == "sb3-sac"

    def check_hyperparams(self, task: TaskSpec, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The resolved hyper-parameters for ``task`` (raises ConfigError on unknown names)."""
        return resolve_hyperparams(self.name, task.trainer_defaults.get(self.name), overrides)

    # ------------------------------------------------------------ the loop
    def train(self, ctx: TrainContext) -> TrainResult:
        import torch
        from stable_baselines3.common.callbacks import CallbackList
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

        torch.set_num_threads(1)
        t0 = time.monotonic()
        hp = resolve_hyperparams(self.name, None, ctx.hyperparams)
        algo_kwargs, policy_kwargs, extras = _split(self.name, hp)
        device = getattr(ctx, "device", "cpu")
        n_envs = int(extras.get("n_envs", 1))

        # 2. envs: each reward-wrapped by the core, then Monitor for SB3's episode stats
        def env_fn(i: int) -> Callable[[], Any]:
            return lambda: Monitor(ctx.make_env(ctx.seed * 1000 + i))

        vec_cls = SubprocVecEnv if extras.get("vec_env") == "subproc" else DummyVecEnv
        venv: Any = vec_cls([env_fn(i) for i in range(n_envs)])
        normalize = bool(extras.get("normalize") or extras.get("normalize_reward"))

        # 3. model: fresh, or the last checkpoint
        ckpts = Checkpoints(ctx.checkpoint_dir)
        latest = ckpts.latest() if ctx.resume else None
        algo = _algo_class(self.name)
        tb_dir = str(Path(ctx.run_dir) / "tb")
        if latest is not None:
            if normalize and latest.get("vecnormalize"):
                venv = VecNormalize.load(str(ckpts.dir / latest["vecnormalize"]), venv)
            model = algo.load(ckpts.dir / latest["model"], env=venv, device=device, tensorboard_log=tb_dir)
            if self.off_policy and latest.get("replay_buffer"):
                model.load_replay_buffer(ckpts.dir / latest["replay_buffer"])
            model.set_random_seed(ctx.seed + int(latest["steps"]))
            start = int(model.num_timesteps)
            ctx.log(f"  resuming {self.name} seed {ctx.seed} from its checkpoint at step {start}")
        else:
            if normalize:
                venv = VecNormalize(venv, norm_obs=True, norm_reward=bool(extras.get("normalize_reward")))
            model = algo(
                extras.get("policy", "MlpPolicy"),
                venv,
                policy_kwargs=policy_kwargs or None,
                tensorboard_log=tb_dir,
                seed=ctx.seed,
                device=device,
                verbose=0,
                **algo_kwargs,
            )
            start = 0
        vecnorm = venv if isinstance(venv, VecNormalize) else None

        def policy_fn(obs: Any) -> Any:
            if vecnorm is not None:
                obs = vecnorm.normalize_obs(obs)
            return model.predict(obs, deterministic=True)[0]

        def save_checkpoint(steps: int, saved_model: Path | None = None) -> None:
            ckpts.save(model, steps, replay=self.off_policy, vecnorm=vecnorm, saved_model=saved_model)

        points: list[Any] = []  # the EvalPoints of this call (after the checkpoint when resuming)
        evaluate = ctx.evaluate

        def record(policy: Callable[[Any], Any], steps: int) -> Any:
            points.append(evaluate(policy, steps))
            return points[-1]

        ctx = dataclasses.replace(ctx, evaluate=record)

        # 4. learn: evaluate and checkpoint from a callback
        if start == 0 and ctx.eval_every:
            ctx.evaluate(policy_fn, 0)
        callbacks = [_eval_and_checkpoint_callback(ctx, policy_fn, save_checkpoint, start, start)]
        if ctx.progress:
            callbacks.append(_progress_callback(ctx.total_steps, start, f"{self.name} seed {ctx.seed}"))
        callbacks.extend(ctx.callbacks)
        remaining = ctx.total_steps - start
        try:
            if remaining > 0:
                model.learn(
                    total_timesteps=remaining,
                    callback=CallbackList(callbacks),
                    reset_num_timesteps=start == 0,
                    tb_log_name=self.name,
                    progress_bar=False,
                )
            steps = int(model.num_timesteps)
            # 5. the final policy (and a final evaluation if the last one was earlier)
            last_eval = callbacks[0].last_eval
            if ctx.eval_every and last_eval < steps:
                ctx.evaluate(policy_fn, steps)
            model_path = Path(ctx.run_dir) / "policy.zip"
            model.save(model_path)
            if vecnorm is not None:
                vecnorm.save(str(Path(ctx.run_dir) / "vecnormalize.pkl"))
            save_checkpoint(steps, saved_model=model_path)  # the final state, for a resume after a late kill
        finally:
            venv.close()
        return TrainResult(
            trainer=self.name,
            seed=ctx.seed,
            steps=steps,
            curve=points,
            model_path=model_path,
            final_success_rate=points[-1].success_rate if points else 0.0,
            wall_time_s=time.monotonic() - t0,
            extra={"hyperparams": _jsonable(hp), "resumed_from": start,
                   **({"replay_buffer_size": int(model.replay_buffer.size())} if self.off_policy else {})},
        )

    # ------------------------------------------------------------ policies
    def load_policy(self, run_dir: str | os.PathLike[str], *, device: str = "cpu") -> Callable[[Any], Any]:
        """The deterministic policy saved in ``run_dir/policy.zip`` (for ``t2r eval`` and videos)."""
        import torch

        torch.set_num_threads(1)
        run_dir = Path(run_dir)
        model = _algo_class(self.name).load(run_dir / "policy.zip", device=device)
        vn_path = run_dir / "vecnormalize.pkl"
        obs_rms = None
        clip_obs = 10.0
        epsilon = 1e-8
        if vn_path.exists():
            import pickle

            with vn_path.open("rb") as f:
                vn = pickle.load(f)
            obs_rms, clip_obs, epsilon = vn.obs_rms, vn.clip_obs, vn.epsilon

        def policy(obs: Any) -> Any:
            if obs_rms is not None:
                import numpy as np

                obs = np.clip((obs - obs_rms.mean) / np.sqrt(obs_rms.var + epsilon), -clip_obs, clip_obs)
            return model.predict(obs, deterministic=True)[0]

        return policy


def _jsonable(d: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, (str, int, float, bool, type(None))):
            out[k] = v
        elif isinstance(v, (list, tuple)):
            out[k] = list(v)
        elif isinstance(v, Mapping):
            out[k] = dict(v)
        else:
            out[k] = repr(v)
    return out
