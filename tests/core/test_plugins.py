"""Entry-point discovery, the allow-list, broken-plugin isolation, duplicates, did-you-mean."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from t2r_core.errors import DuplicateNameError, UnknownNameError
from tests.conftest import pip_install_target, run_t2r

PLUGIN_KEYS = {"name", "distribution", "version", "hooks", "registers", "status"}


def make_project(root: Path, dist: str, module: str, source: str) -> Path:
    proj = root / dist
    (proj / module).mkdir(parents=True)
    (proj / module / "__init__.py").write_text("")
    (proj / module / "plugin.py").write_text(textwrap.dedent(source))
    (proj / "pyproject.toml").write_text(
        textwrap.dedent(
            f"""
            [build-system]
            requires = ["setuptools>=68"]
            build-backend = "setuptools.build_meta"
            [project]
            name = "{dist}"
            version = "9.9.1"
            [project.entry-points.text2reward]
            {module} = "{module}.plugin"
            [tool.setuptools]
            packages = ["{module}"]
            """
        )
    )
    return proj


FAMILY_PLUGIN = """
from t2r_core import hookimpl, TaskSpec

class Fam:
    family = "{family}"
    def tasks(self):
        return [TaskSpec(id="{family}/t", family="{family}", instruction="x", env_id="Pendulum-v1", success="s")]
    def describe(self, task): return "class Env:\\n    self.x : float\\n"
    def make_env(self, task, *, seed=None, render_mode=None): raise NotImplementedError
    def view(self, env): return env
    def success(self, env, info): return False
    def examples(self): return []

@hookimpl
def register_envs(register):
    register(Fam())
"""


@pytest.fixture(scope="module")
def broken_plugins(tmp_path_factory) -> Path:
    """Two real distributions: one that fails to import, one whose hook raises."""
    src = tmp_path_factory.mktemp("broken-src")
    site = tmp_path_factory.mktemp("broken-site")
    projects = [
        make_project(src, "t2r-broken-import", "t2r_broken_import", "import no_such_module_anywhere\n"),
        make_project(
            src,
            "t2r-broken-hook",
            "t2r_broken_hook",
            """
            from t2r_core import hookimpl
            @hookimpl
            def register_trainers(register):
                raise RuntimeError("boom in hook")
            """,
        ),
    ]
    for p in projects:
        pip_install_target(p, site)
    return site


@pytest.fixture(scope="module")
def dup_plugin(tmp_path_factory) -> Path:
    """A real distribution registering the family 'pendulum' again."""
    src = tmp_path_factory.mktemp("dup-src")
    proj = make_project(src, "t2r-dup-pendulum", "t2r_dup_pendulum", FAMILY_PLUGIN.format(family="pendulum"))
    return pip_install_target(proj, tmp_path_factory.mktemp("dup-site"))


def plugins_json(*pythonpath: Path, env: dict[str, str] | None = None) -> list[dict]:
    res = run_t2r("plugins", "list", "--json", pythonpath=list(pythonpath), env=env)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_example_plugin_is_discovered_through_entry_points(example_plugin_path):
    infos = {p["name"]: p for p in plugins_json(example_plugin_path)}
    p = infos["t2r_pendulum"]
    assert p["distribution"] == "t2r-pendulum"
    assert p["version"] == "0.1.0"
    assert p["status"] == "ok"
    assert p["hooks"] == ["register_envs"]
    assert p["registers"] == {"envs": ["pendulum"], "tasks": ["pendulum/swing-up"]}
    for info in infos.values():
        assert set(info) == PLUGIN_KEYS
        assert isinstance(info["registers"], dict)
        assert all(isinstance(v, list) for v in info["registers"].values())
    # the core's own built-ins come through the same entry-point group
    assert infos["t2r_core"]["distribution"] == "text2reward"


def test_tasks_list_json_schema(example_plugin_path):
    res = run_t2r("tasks", "list", "--family", "pendulum", "--json", pythonpath=[example_plugin_path])
    assert res.returncode == 0, res.stderr
    tasks = json.loads(res.stdout)
    assert tasks == [
        {
            "id": "pendulum/swing-up",
            "family": "pendulum",
            "instruction": "Swing the pendulum up and keep it upright.",
            "success": tasks[0]["success"],
            "has_oracle": True,
        }
    ]
    assert "consecutive steps" in tasks[0]["success"]


def test_allow_list_restricts_what_loads(example_plugin_path):
    only_core = {p["name"] for p in plugins_json(example_plugin_path, env={"T2R_LOAD_PLUGINS": "t2r_core"})}
    assert only_core == {"t2r_core"}
    by_dist = {p["name"] for p in plugins_json(example_plugin_path, env={"T2R_LOAD_PLUGINS": "t2r-pendulum"})}
    assert by_dist == {"t2r_pendulum"}
    assert plugins_json(example_plugin_path, env={"T2R_LOAD_PLUGINS": ""}) == []


def test_broken_plugins_are_reported_and_the_others_keep_working(example_plugin_path, broken_plugins):
    infos = {p["name"]: p for p in plugins_json(example_plugin_path, broken_plugins)}
    broken = infos["t2r_broken_import"]
    assert broken["status"].startswith("error: failed to import")
    assert "no_such_module_anywhere" in broken["status"]
    assert "boom in hook" in infos["t2r_broken_hook"]["status"]
    assert "register_trainers raised RuntimeError" in infos["t2r_broken_hook"]["status"]
    assert infos["t2r_core"]["status"] == "ok"
    # the other plugins still register and their tasks still list
    assert infos["t2r_pendulum"]["status"] == "ok"
    res = run_t2r("tasks", "list", "--json", pythonpath=[example_plugin_path, broken_plugins])
    assert res.returncode == 0, res.stderr
    assert "pendulum/swing-up" in {t["id"] for t in json.loads(res.stdout)}


def test_duplicate_names_name_both_distributions(example_plugin_path, dup_plugin):
    infos = {p["name"]: p for p in plugins_json(example_plugin_path, dup_plugin)}
    statuses = " ".join(p["status"] for p in infos.values())
    assert "registered by both" in statuses
    assert "t2r-pendulum" in statuses and "t2r-dup-pendulum" in statuses
    # looking the conflicted name up is a clear error naming both
    import sys

    from t2r_core.plugins import Registry

    sys.path[:0] = [str(example_plugin_path), str(dup_plugin)]
    try:
        reg = Registry()
        with pytest.raises(DuplicateNameError, match="t2r-dup-pendulum"):
            reg.env("pendulum")
    finally:
        del sys.path[:2]


def test_unknown_names_suggest_the_closest(with_example_plugin):
    reg = with_example_plugin
    with pytest.raises(UnknownNameError, match="did you mean 'pendulum/swing-up'"):
        reg.task("pendulum/swing-upp")
    with pytest.raises(UnknownNameError, match="did you mean 'lexical'"):
        reg.retriever("lexicl")
    res = run_t2r("tasks", "list", "--family", "pendulm")
    assert res.returncode == 2
    assert "unknown environment family 'pendulm'" in res.stderr


def test_in_process_plugins_register_like_entry_points():
    import types

    from t2r_core import hookimpl
    from t2r_core.plugins import Registry

    mod = types.ModuleType("inproc")

    @hookimpl
    def register_trainers(register):
        register("my-trainer", lambda: object(), description="test")

    mod.register_trainers = register_trainers
    reg = Registry([], extra_plugins=[("inproc", mod)])
    assert reg.trainer("my-trainer").plugin == "inproc"
    info = reg.plugins["inproc"].to_dict()
    assert info["registers"] == {"trainers": ["my-trainer"]} and info["status"] == "ok"
