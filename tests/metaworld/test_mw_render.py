"""``make_env(render_mode="rgb_array")`` renders upright frames (the corner cameras of 3.1.1 do not)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest


def _wood(frame: np.ndarray) -> np.ndarray:
    """Pixels of the wooden table top (brown: R > G > B by moderate margins; the red robot has R >> G)."""
    f = frame.astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return (r - g >= 15) & (r - g <= 70) & (g - b >= 10) & (r > 70)


@pytest.mark.parametrize("name", ["drawer-open", "door-close"])
def test_frames_are_upright(name, abstraction, task_by_name, tmp_path):
    imageio = pytest.importorskip("imageio")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = abstraction.make_env(task_by_name[name], seed=0, render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=0)
        policy = abstraction.expert_policy(task_by_name[name])
        for _ in range(10):
            obs, *_ = env.step(policy(obs))
        frame = env.render()
    finally:
        env.close()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not blank
    wood = _wood(frame)
    third = frame.shape[0] // 3
    # the camera looks down at the table: the table fills the bottom of the frame, not the top
    assert wood[-third:].mean() > 0.5
    assert wood[:third].mean() < 0.1
    path = tmp_path / f"{name}.png"
    imageio.imwrite(path, frame)
    assert path.stat().st_size > 1000
