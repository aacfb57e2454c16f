"""The core CLI commands and the programmatic API."""

from __future__ import annotations

import json
import subprocess
import sys

import t2r_core
from tests.conftest import run_t2r


def test_version():
    res = run_t2r("--version")
    assert res.returncode == 0 and t2r_core.__version__ in res.stdout


def test_plugins_list_human_output(example_plugin_path):
    res = run_t2r("plugins", "list", pythonpath=[example_plugin_path])
    assert res.returncode == 0, res.stderr
    assert "t2r_pendulum" in res.stdout and "t2r-pendulum" in res.stdout


def test_config_show_is_valid_toml(tmp_path):
    import tomllib

    res = run_t2r("config", "show", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = tomllib.loads(res.stdout)
    assert data["llm"]["temperature"] == 0.7 and data["retriever"]["k"] == 1


def test_programmatic_api(with_example_plugin):
    names = [p.name for p in t2r_core.list_plugins()]
    assert "t2r_pendulum" in names
    task, fam = t2r_core.get_task("pendulum/swing-up")
    assert fam.family == "pendulum" and task.max_episode_steps == 200
    assert [t.id for t in t2r_core.list_tasks("pendulum")] == ["pendulum/swing-up"]
    assert isinstance(t2r_core.load_config(), t2r_core.Config)


def test_plugins_list_imports_no_heavy_dependency():
    heavy = ["torch", "mujoco", "litellm", "chromadb", "sentence_transformers", "metaworld", "stable_baselines3"]
    code = (
        "import sys, json; from t2r_core.cli import main\n"
        "try:\n    main(['plugins', 'list', '--json'])\nexcept SystemExit:\n    pass\n"
        f"print(json.dumps([m for m in {heavy!r} if m in sys.modules]), file=sys.stderr)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    loaded = json.loads(res.stderr.strip().splitlines()[-1])
    assert loaded == [], f"`t2r plugins list` imported heavy modules: {loaded}"
