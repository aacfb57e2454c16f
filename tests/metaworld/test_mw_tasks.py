"""The family registers through its entry point; the task table matches the paper."""

from __future__ import annotations

import json
import subprocess
import sys

from t2r_core.abstraction import parse_description
from tests.conftest import run_t2r

INSTRUCTIONS = {
    "metaworld/drawer-open": "Open a drawer by its handle.",
    "metaworld/drawer-close": "Close a drawer by its handle.",
    "metaworld/window-open": "Push and open a sliding window by its handle.",
    "metaworld/window-close": "Push and close a sliding window by its handle.",
    "metaworld/button-press": "Press a button in y coordination.",
    "metaworld/sweep-into": "Sweep a puck from the initial position into a hole.",
    "metaworld/door-unlock": "Unlock the door by rotating the lock counter-clockwise.",
    "metaworld/door-close": "Close a door with a revolving joint by pushing the door's handle.",
    "metaworld/handle-press": "Press a handle down.",
    "metaworld/handle-press-side": "Press a handle down sideways.",
}


def test_cli_lists_the_ten_tasks():
    proc = run_t2r("tasks", "list", "--family", "metaworld", "--json")
    assert proc.returncode == 0, proc.stderr
    items = json.loads(proc.stdout)
    assert {t["id"]: t["instruction"] for t in items} == INSTRUCTIONS
    assert all(t["has_oracle"] for t in items)


def test_plugin_import_is_light():
    code = (
        "import sys, t2r_metaworld.plugin as p; from t2r_core.plugins import get_registry; "
        "r = get_registry(); assert 'metaworld' in r.envs, r.plugins; "
        "print(sorted(m for m in ('metaworld', 'mujoco', 'torch', 'gymnasium.envs.mujoco') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_task_specs(abstraction):
    specs = {t.id: t for t in abstraction.tasks()}
    assert list(specs) == list(INSTRUCTIONS)
    for spec in specs.values():
        assert spec.family == "metaworld"
        assert spec.max_episode_steps == 500
        assert spec.default_trainer == "sb3-sac"
        assert spec.has_oracle
        assert spec.robot and "Box(-1, 1, (4,)" in spec.action_space
        sac = spec.trainer_defaults["sb3-sac"]
        assert sac["gamma"] == 0.99 and sac["target_update_interval"] == 2
        assert sac["learning_rate"] == 3e-4 and sac["train_freq"] == 1 and sac["tau"] == 5e-3
        assert sac["gradient_steps"] == 1 and sac["learning_starts"] == 4000
        assert sac["net_arch"] == [256, 256, 256] and sac["batch_size"] == 512
        assert sac["ent_coef"] == "auto_0.1" and sac["max_episode_steps"] == 500
        assert sac["total_steps"] > 0


def test_sb3_accepts_the_defaults(abstraction):
    """The sb3 trainer plugin resolves our defaults (when it is installed)."""
    try:
        from t2r_sb3.trainers import resolve_hyperparams
    except ImportError:  # pragma: no cover - the trainer is another distribution
        return
    spec = abstraction.tasks()[0]
    hp = resolve_hyperparams("sb3-sac", spec.trainer_defaults["sb3-sac"], None)
    for key, value in spec.trainer_defaults["sb3-sac"].items():
        assert hp[key] == value, key


def test_descriptions_parse_with_env_root_and_only_the_tasks_object(abstraction):
    objects = {"Drawer", "Window", "Button", "Puck", "Lock", "Door", "Handle"}
    for task in abstraction.tasks():
        abst = parse_description(abstraction.describe(task))
        assert abst.root == "Env"
        assert list(abst.classes)[-1] == "Env"
        present = objects & set(abst.classes)
        assert len(present) == 1, (task.id, present)
        root = abst.classes["Env"]
        assert {"robot", "goal_position", "dt"} <= set(root.attrs)
        robot = abst.classes["Robot"]
        assert {"ee_position", "prev_ee_position", "gripper_openness", "left_finger_position"} <= set(robot.attrs)


def test_knowledge_mentions_the_action_convention(abstraction):
    for task in abstraction.tasks():
        k = abstraction.knowledge(task)
        assert "+1 closes" in k and "0.01 m" in k


def test_examples_are_expert_rewards_for_every_task(abstraction):
    ex = abstraction.examples()
    assert {e.task_id for e in ex} == set(INSTRUCTIONS)
    for e in ex:
        assert e.family == "metaworld" and e.provenance == "expert"
        assert e.instruction == INSTRUCTIONS[e.task_id]
        assert "def compute_dense_reward(self, action)" in e.code
