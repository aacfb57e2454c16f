"""Constructed pool entries for the retrieval tests (importable from child processes too)."""

from __future__ import annotations

from t2r_core.protocols import RewardExample

CODE = "import numpy as np\n\n\ndef compute_dense_reward(self, action) -> float:\n    return {value}\n"

# (task id, instruction): two families with overlapping words, so that only the
# family filter keeps a query for one family from matching the other.
POOL = [
    ("mujoco/hopper-move-forward", "Make the hopper move forward as fast as possible."),
    ("mujoco/hopper-front-flip", "Make the hopper perform a front flip."),
    ("mujoco/hopper-back-flip", "Make the hopper perform a back flip."),
    ("mujoco/ant-move-forward", "Make the ant move forward as fast as possible."),
    ("mujoco/ant-lie-down", "Make the ant lie down on its back."),
    ("mujoco/ant-wave-leg", "Make the ant wave its front leg while standing."),
    ("metaworld/drawer-open", "Open the drawer by pulling its handle."),
    ("metaworld/drawer-close", "Close the drawer by pushing it in."),
    ("metaworld/window-open", "Push and open the window."),
    ("metaworld/button-press", "Press the button from the front."),
    ("metaworld/reach", "Move the gripper forward to reach the goal position."),
]


def make_examples(pool=POOL, *, offset: float = 0.0) -> list[RewardExample]:
    return [
        RewardExample(
            instruction=instr,
            code=CODE.format(value=float(i) + offset),
            task_id=tid,
            family=tid.split("/", 1)[0],
        )
        for i, (tid, instr) in enumerate(pool)
    ]
