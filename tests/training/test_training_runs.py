"""Short real trainings: PPO and SAC on generated rewards, seeds, failures, iterations, eval."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import pytest
from training_helpers import FAST_PPO, TASK, t2r_api

from t2r_core.errors import ConfigError, RewardCodeError

pytestmark = pytest.mark.slow


def test_ppo_run_with_generated_reward(ppo_run):
    res = ppo_run
    assert res.state == "done", res.error
    data = json.loads((res.path / "run.json").read_text())
    stages = data["iterations"][0]["stages"]
    assert {k: v["state"] for k, v in stages.items()} == {s: "done" for s in stages}
    assert stages["generate"]["origin"] == "library"  # offline: a reused verified reward, and it says so
    assert "reused" in stages["generate"]["note"]
    it = res.path / "iter-1"
    for name in ("prompt.md", "reply.md", "reward.py", "validation.json", "success.png", "rollout.mp4"):
        assert (it / name).is_file(), name
    assert json.loads((it / "validation.json").read_text())["valid"] is True
    seed = res.seeds[0]
    assert seed.state == "done" and seed.steps >= 4096
    steps = [p.steps for p in seed.curve]
    assert steps[0] == 0 and steps[-1] >= 4096 and steps == sorted(set(steps))
    assert all(0.0 <= p.success_rate <= 1.0 and p.episodes == 3 for p in seed.curve)
    ev = stages["evaluate"]
    assert ev["episodes"] == 20 and res.success_rate == ev["seeds"]["0"]  # a fresh final evaluation
    assert res.success_rate in {k / 20 for k in range(21)}
    assert seed.policy_path is not None and seed.policy_path.stat().st_size > 0
    assert (seed.dir / "checkpoints" / "latest.json").is_file()
    assert list((seed.dir / "tb").rglob("events.out.tfevents.*")), "TensorBoard scalars"
    assert res.report_path is not None and res.video_path is not None
    assert [v.name for v in (seed.dir / "videos").glob("*.mp4")] == ["step-000004096.mp4"]  # video_every
    hp = data["training"]["hyperparams"]
    assert hp["n_envs"] == 4 and hp["n_steps"] == 512  # the table's 2048-step rollout kept with 4 envs
    assert hp["net_arch"] == [256, 256]  # the task's table


def test_sac_run_with_generated_reward_checkpoints_replay_buffer(tmp_path, mujoco_available):
    api = t2r_api(tmp_path, trainer="sb3-sac", eval_every=500, checkpoint_every=500, eval_episodes=2, video=False,
                  hyperparams={"learning_starts": 300, "buffer_size": 5000, "batch_size": 64,
                               "net_arch": [64, 64]})
    res = api.run(TASK, steps=2000)
    assert res.state == "done", res.error
    ck = res.seeds[0].dir / "checkpoints"
    latest = json.loads((ck / "latest.json").read_text())
    assert latest["steps"] >= 2000 and (ck / latest["replay_buffer"]).is_file()
    assert [p.steps for p in res.seeds[0].curve][:3] == [0, 500, 1000]
    assert json.loads((res.path / "run.json").read_text())["training"]["trainer"] == "sb3-sac"


def test_several_seeds_give_mean_and_std(tmp_path, mujoco_available):
    api = t2r_api(tmp_path, hyperparams=FAST_PPO, eval_every=2048, eval_episodes=2, video=False)
    res = api.train(TASK, reward="expert", seeds=[0, 1], steps=2048)
    assert res.state == "done"
    assert sorted(res.curves) == [0, 1] and all(len(c) == 2 for c in res.curves.values())
    data = json.loads((res.path / "run.json").read_text())
    finals = list(data["iterations"][0]["stages"]["evaluate"]["seeds"].values())
    assert len(finals) == 2
    assert res.success_rate == pytest.approx(sum(finals) / 2)
    assert res.success_std == pytest.approx(abs(finals[0] - finals[1]) / 2)
    assert res.plot_path is not None and res.plot_path.is_file()
    assert "over 2 seeds" in res.summary() or res.success_std == 0


def test_unknown_hyperparameter_is_a_clear_error_before_any_work(tmp_path, mujoco_available):
    api = t2r_api(tmp_path, hyperparams={"n_epoch": 3})
    with pytest.raises(ConfigError) as info:
        api.train(TASK, reward="expert", steps=100)
    assert "unknown hyper-parameter for sb3-ppo: 'n_epoch'" in info.value.message
    assert "n_epochs" in info.value.message  # did you mean
    assert not list(tmp_path.glob("*/run.json"))


FAILING_REWARD = """\
import numpy as np


def compute_dense_reward(self, action) -> float:
    self.calls = self.calls + 1 if hasattr(self, "calls") else 1
    # after a few hundred steps, the first fully saturated (exploration) action divides by zero
    if self.calls > 600 and float(np.min(np.abs(action))) >= 0.999:
        return 1.0 / (self.calls - self.calls)
    return float(self.robot.torso.velocity[0])
"""


def test_reward_failure_stops_training_and_keeps_the_run(tmp_path, mujoco_available):
    reward = tmp_path / "reward.py"
    reward.write_text(FAILING_REWARD)
    api = t2r_api(tmp_path / "runs", eval_every=256, checkpoint_every=256, eval_episodes=2, video=False,
                  hyperparams={"n_envs": 1, "n_steps": 256, "batch_size": 64, "n_epochs": 2})
    with pytest.raises(RewardCodeError) as info:
        api.train(TASK, reward=str(reward), steps=20000)
    assert info.value.error_type == "runtime_error"
    assert "ZeroDivisionError" in info.value.message
    run_dir = next((tmp_path / "runs").iterdir())
    data = json.loads((run_dir / "run.json").read_text())
    assert data["state"] == "failed"
    assert data["error"]["error_type"] == "runtime_error"
    it = data["iterations"][0]
    assert it["stages"]["train"]["state"] == "failed"
    assert it["seeds"]["0"]["state"] == "failed"
    assert it["seeds"]["0"]["error"]["error_type"] == "runtime_error"
    # what was recorded before the failure is kept
    from t2r_core.evaluation import read_curve

    curve = read_curve(run_dir / "iter-1" / "seed-0" / "curves.csv")
    assert [p.steps for p in curve][:3] == [0, 256, 512]
    latest = json.loads((run_dir / "iter-1" / "seed-0" / "checkpoints" / "latest.json").read_text())
    assert latest["steps"] >= 512
    html = (run_dir / "report.html").read_text()
    assert "ZeroDivisionError" in html and "runtime_error" in html


def test_feedback_iteration_appends_iter_2_and_keeps_iter_1(ppo_run, tmp_path):
    import shutil

    from t2r_core.config import Config
    from t2r_core.pipeline import Pipeline

    # work on a copy so the shared run stays as it is
    src = ppo_run.path
    dst = tmp_path / src.name
    shutil.copytree(src, dst)
    before = {p.relative_to(dst): hashlib.sha256(p.read_bytes()).hexdigest()
              for p in (dst / "iter-1").rglob("*") if p.is_file()}
    cfg = Config.model_validate(json.loads((dst / "run.json").read_text())["config"])
    cfg.runs_dir = str(tmp_path)
    cfg.trainer.video = False
    code = (dst / "iter-1" / "reward.py").read_text().replace("2.0 * forward", "3.0 * forward")
    res = Pipeline(cfg).add_iteration(str(dst), feedback="hop faster", reward_code=code)
    assert res.iteration == 2 and res.state == "done"
    after = {p.relative_to(dst): hashlib.sha256(p.read_bytes()).hexdigest()
             for p in (dst / "iter-1").rglob("*") if p.is_file()}
    assert after == before  # iteration 1 untouched
    data = json.loads((dst / "run.json").read_text())
    assert [i["n"] for i in data["iterations"]] == [1, 2]
    assert data["iterations"][1]["feedback"] == "hop faster"
    html = (dst / "report.html").read_text()
    assert "Reward diff: iteration 1 → 2" in html and "3.0 * forward" in html
    # a feedback iteration without code: generated again, the prompt carrying code, observation and feedback
    res3 = Pipeline(cfg).add_iteration(str(dst), feedback="lift the foot higher")
    assert res3.iteration == 3 and res3.state == "done"
    prompt = (dst / "iter-3" / "prompt.md").read_text()
    assert "lift the foot higher" in prompt and "3.0 * forward" in prompt
    assert "succeeded in" in prompt  # what was seen in iteration 2
    assert (dst / "iter-2" / "reward.py").read_text() == code


def test_cli_eval_reevaluates_with_video(ppo_run):
    env = dict(os.environ, T2R_RUNS_DIR=str(ppo_run.path.parent))
    p = subprocess.run([sys.executable, "-m", "t2r_core", "eval", ppo_run.id, "--episodes", "2", "--video", "--json"],
                       capture_output=True, text=True, env=env, timeout=300, cwd=ppo_run.path.parent)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["episodes"] == 2 and 0.0 <= out["success_rate"] <= 1.0
    assert (ppo_run.path / out["video"]).is_file()
    data = json.loads((ppo_run.path / "run.json").read_text())
    assert data["iterations"][0]["evaluations"][-1]["episodes"] == 2


def test_cli_train_errors_exit_nonzero_with_a_message(tmp_path, mujoco_available):
    env = dict(os.environ, T2R_RUNS_DIR=str(tmp_path))
    p = subprocess.run([sys.executable, "-m", "t2r_core", "train", TASK, "--reward", "expert", "--hp", "bogus=1"],
                       capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert p.returncode == 2 and "unknown hyper-parameter for sb3-ppo: 'bogus'" in p.stderr
    p = subprocess.run([sys.executable, "-m", "t2r_core", "run", "--resume", "no-such-run"],
                       capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert p.returncode != 0 and "no run 'no-such-run'" in p.stderr


def test_sac_resumes_from_checkpoint_with_its_replay_buffer(tmp_path, mujoco_available):
    """The trainer alone: train 600 steps, then ask for 1200 with resume — it continues at 600."""
    from t2r_core.evaluation import CurveLog, Evaluator, read_curve
    from t2r_core.plugins import get_registry
    from t2r_core.protocols import TrainContext
    from t2r_core.wrapper import RewardWrapper, load_reward

    reg = get_registry()
    spec, ab = reg.task(TASK)
    code = next(e.code for e in ab.examples() if e.task_id == spec.id)
    trainer = reg.trainer("sb3-sac").factory()
    hp = trainer.check_hyperparams(spec, {"learning_starts": 200, "buffer_size": 3000, "net_arch": [32, 32],
                                          "batch_size": 32})

    def make_env(seed=None):
        return RewardWrapper(ab.make_env(spec, seed=seed), ab, load_reward(code))

    def ctx(total: int, resume: bool) -> TrainContext:
        ev = Evaluator(spec, ab, make_env, episodes=1, curve=CurveLog(tmp_path / "curves.csv"))
        return TrainContext(task=spec, seed=0, total_steps=total, hyperparams=hp, run_dir=tmp_path,
                            make_env=make_env, evaluate=ev, eval_every=300, checkpoint_dir=tmp_path / "ck",
                            checkpoint_every=300, resume=resume, log=lambda m: None)

    first = trainer.train(ctx(600, False))
    assert first.steps == 600 and [p.steps for p in first.curve] == [0, 300, 600]
    latest = json.loads((tmp_path / "ck" / "latest.json").read_text())
    assert latest["steps"] == 600 and (tmp_path / "ck" / latest["replay_buffer"]).is_file()
    second = trainer.train(ctx(1200, True))
    assert second.extra["resumed_from"] == 600 and second.steps == 1200
    assert first.extra["replay_buffer_size"] == 600
    assert second.extra["replay_buffer_size"] == 1200  # the transitions before the checkpoint were restored
    assert [p.steps for p in second.curve] == [900, 1200]  # no second evaluation at step 0
    assert [p.steps for p in read_curve(tmp_path / "curves.csv")] == [0, 300, 600, 900, 1200]
    policy = trainer.load_policy(tmp_path)
    env = make_env(0)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(policy(obs).astype(env.action_space.dtype))


def test_api_evaluate_returns_success_rates_and_paths(ppo_run):
    ev = t2r_api(ppo_run.path.parent).evaluate(ppo_run.id, episodes=2)
    assert ev.run_id == ppo_run.id and ev.episodes == 2
    assert 0.0 <= ev.success_rate <= 1.0 and set(ev.seeds) == {"0"}
    assert ev.report_path.is_file() and ev.video_path is None
    res = t2r_api(ppo_run.path.parent).result(ppo_run.id)
    assert res.state == "done" and res.curves[0] == ppo_run.curves[0]


def test_cli_runs_list_and_compare(ppo_run, tmp_path):
    env = dict(os.environ, T2R_RUNS_DIR=str(ppo_run.path.parent))
    p = subprocess.run([sys.executable, "-m", "t2r_core", "runs", "list", "--json"], capture_output=True, text=True,
                       env=env, timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    assert any(r["id"] == ppo_run.id and r["state"] == "done" for r in rows)
    out = tmp_path / "cmp.png"
    p = subprocess.run([sys.executable, "-m", "t2r_core", "runs", "compare", ppo_run.id, "latest", "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:4] == b"\x89PNG"


class _RandomTrainer:
    """A third-party trainer with only the protocol's `train` (no check_hyperparams, no load_policy)."""

    name = "random-search"

    def train(self, ctx):
        from t2r_core.protocols import TrainResult

        env = ctx.make_env(ctx.seed)
        env.action_space.seed(ctx.seed)
        env.reset(seed=ctx.seed)
        points = [ctx.evaluate(lambda obs: env.action_space.sample(), 0)]
        for t in range(1, ctx.total_steps + 1):
            _, _, term, trunc, info = env.step(env.action_space.sample())
            assert "env_reward" in info
            if term or trunc:
                env.reset()
            if t % ctx.eval_every == 0:
                points.append(ctx.evaluate(lambda obs: env.action_space.sample(), t))
        return TrainResult(trainer=self.name, seed=ctx.seed, steps=ctx.total_steps, curve=points)


class _RandomPlugin:
    from t2r_core import hookimpl

    @staticmethod
    @hookimpl
    def register_trainers(register):
        register("random-search", _RandomTrainer, description="random actions (test plugin)")


def test_a_trainer_plugin_with_only_train_runs_through_the_pipeline(tmp_path, mujoco_available):
    from t2r_core.config import load_config
    from t2r_core.pipeline import Pipeline
    from t2r_core.plugins import Registry

    reg = Registry(extra_plugins=[("random_plugin", _RandomPlugin)])
    cfg = load_config(None, environ={}, cwd=str(tmp_path),
                      overrides={"runs_dir": str(tmp_path), "trainer": {"name": "random-search", "total_steps": 400,
                                                                         "eval_every": 200, "eval_episodes": 2}})
    pipe = Pipeline(cfg, registry=reg)
    res = pipe.execute(pipe.create_run(TASK, reward="expert"))
    assert res.state == "done"
    assert [p.steps for p in res.seeds[0].curve] == [0, 200, 400]
    assert res.success_rate == res.seeds[0].curve[-1].success_rate  # no load_policy: the last curve point
    assert res.video_path is None and res.report_path.is_file()
