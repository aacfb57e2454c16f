"""Success criteria with episode memory, and the wrapper that runs them.

Each criterion is a small class with ``reset(state)`` and ``update(state) ->
bool`` over a :class:`State` snapshot, so it can be driven by a real env or by
a synthetic sequence of states (tests). :class:`TrackerWrapper` (installed by
``make_env``) builds the snapshot from ``env.unwrapped.data`` after every
reset and step, refreshes body positions (``mj_kinematics``), and reports

- ``info["success"]``: the criterion holds at this step (an episode succeeds
  if it holds at any step),
- ``info["episode_success"]``: it has held at some step of this episode,
- ``info["t2r"]``: the criterion's progress figures (displacement, rotation...).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from t2r_mujoco.tasks import CRITERIA

__all__ = [
    "State",
    "Criterion",
    "MoveForward",
    "Flip",
    "WaveLeg",
    "LieDown",
    "make_criterion",
    "TrackerWrapper",
    "count_swings",
]

_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


@dataclass(slots=True)
class State:
    """What the criteria read from the simulator at one step."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    pitch: float = 0.0  # Hopper: rotation about y (any branch; the criteria unwrap it step to step)
    up_z: float = 1.0  # Ant: z of the torso's up axis
    speed: float = 0.0  # torso linear speed (m/s)
    foot_z: float = 0.0  # Ant: height of the front-right foot tip (m)
    healthy: bool = True  # gymnasium's healthy test; evaluated at final steps only (no criterion reads it before)
    final: bool = False  # this step ends the episode by its time limit (truncation, not a fall)


class Criterion:
    """Base class: ``reset`` at episode start, ``update`` after each step."""

    def reset(self, s: State) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def update(self, s: State) -> bool:  # pragma: no cover - interface
        raise NotImplementedError

    def metrics(self) -> dict[str, float]:
        return {}


class MoveForward(Criterion):
    """At the episode's time limit: healthy and torso x at least ``distance`` ahead of its reset x.

    Falling ends these episodes (gymnasium's termination), so "healthy at the
    time limit" means the robot never fell.
    """

    def __init__(self, distance: float) -> None:
        self.distance = distance
        self.x0 = 0.0
        self.disp = 0.0

    def reset(self, s: State) -> None:
        self.x0 = s.x
        self.disp = 0.0

    def update(self, s: State) -> bool:
        self.disp = s.x - self.x0
        return bool(s.final and s.healthy and self.disp >= self.distance)

    def metrics(self) -> dict[str, float]:
        return {"x_displacement": self.disp}


class Flip(Criterion):
    """Net unwrapped rotation >= ``rotation`` in ``direction`` (+1 forward), then upright.

    The pitch is unwrapped step to step (a step's change is taken in [-pi, pi)),
    so any branch of the angle may be fed in.
    """

    def __init__(self, direction: int, rotation: float, upright_pitch: float, min_z: float) -> None:
        self.direction = 1 if direction >= 0 else -1
        self.rotation = rotation
        self.upright_pitch = upright_pitch
        self.min_z = min_z
        self.prev = 0.0
        self.total = 0.0
        self.done = False

    def reset(self, s: State) -> None:
        self.prev = s.pitch
        self.total = 0.0
        self.done = False

    def update(self, s: State) -> bool:
        self.total += _wrap(s.pitch - self.prev)
        self.prev = s.pitch
        if self.direction * self.total >= self.rotation - 1e-9:
            self.done = True
        return bool(self.done and abs(_wrap(s.pitch)) < self.upright_pitch and s.z > self.min_z)

    def metrics(self) -> dict[str, float]:
        return {"rotation": self.total, "flip_done": float(self.done)}


def count_swings(heights: Any, hysteresis: float) -> int:
    """Direction reversals of a sequence, ignoring wiggles smaller than ``hysteresis``.

    A reversal counts once the sequence has moved back by at least
    ``hysteresis`` from its last extreme; the first move sets the direction.
    """
    it = iter(heights)
    try:
        lo = hi = float(next(it))
    except StopIteration:
        return 0
    direction = 0  # +1 rising, -1 falling, 0 not yet known
    ext = lo
    swings = 0
    for raw in it:
        h = float(raw)
        if direction == 0:
            lo, hi = min(lo, h), max(hi, h)
            if h - lo >= hysteresis:
                direction, ext = 1, h
            elif hi - h >= hysteresis:
                direction, ext = -1, h
        elif direction == 1:
            if h > ext:
                ext = h
            elif ext - h >= hysteresis:
                swings, direction, ext = swings + 1, -1, h
        else:
            if h < ext:
                ext = h
            elif h - ext >= hysteresis:
                swings, direction, ext = swings + 1, 1, h
    return swings


class WaveLeg(Criterion):
    """Torso stays in place and steady; the front-right foot oscillates up and down, lifted.

    Over the last ``window`` steps: the front-right foot tip's height spans at
    least ``amplitude`` with at least ``swings`` reversals and reaches
    ``lift`` (clear of the ground); the torso's height varies by at most
    ``max_bob`` and it never tilts below ``min_up`` (up-vector z). At every
    step since reset the torso stayed within ``max_drift`` (xy) of its start.
    """

    def __init__(
        self,
        max_drift: float,
        window: float,
        amplitude: float,
        swings: float,
        min_up: float,
        lift: float = 0.2,
        max_bob: float = 0.1,
    ) -> None:
        self.max_drift = max_drift
        self.window = int(window)
        self.amplitude = amplitude
        self.swings = int(swings)
        self.min_up = min_up
        self.lift = lift
        self.max_bob = max_bob
        self.heights: deque[float] = deque(maxlen=self.window)
        self.torso_z: deque[float] = deque(maxlen=self.window)
        self.up: deque[float] = deque(maxlen=self.window)
        self.x0 = self.y0 = 0.0
        self.stayed = True
        self.drift = 0.0
        self.span = 0.0
        self.n_swings = 0

    def reset(self, s: State) -> None:
        self.x0, self.y0 = s.x, s.y
        self.stayed = True
        for q in (self.heights, self.torso_z, self.up):
            q.clear()
        self.drift = self.span = 0.0
        self.n_swings = 0

    def update(self, s: State) -> bool:
        self.drift = math.hypot(s.x - self.x0, s.y - self.y0)
        if self.drift > self.max_drift:
            self.stayed = False
        self.heights.append(s.foot_z)
        self.torso_z.append(s.z)
        self.up.append(s.up_z)
        self.span = max(self.heights) - min(self.heights)
        self.n_swings = 0
        if len(self.heights) < self.window or not self.stayed or self.span < self.amplitude:
            return False
        self.n_swings = count_swings(self.heights, self.amplitude / 2)
        return bool(
            self.n_swings >= self.swings
            and max(self.heights) >= self.lift
            and max(self.torso_z) - min(self.torso_z) <= self.max_bob
            and min(self.up) > self.min_up
        )

    def metrics(self) -> dict[str, float]:
        return {"drift": self.drift, "foot_span": self.span, "swings": float(self.n_swings), "stayed": float(self.stayed)}


class LieDown(Criterion):
    """Torso low, still and belly-down for ``hold`` consecutive steps."""

    def __init__(self, max_z: float, max_speed: float, min_up: float, hold: float) -> None:
        self.max_z = max_z
        self.max_speed = max_speed
        self.min_up = min_up
        self.hold = int(hold)
        self.count = 0

    def reset(self, s: State) -> None:
        self.count = 0

    def update(self, s: State) -> bool:
        if s.z < self.max_z and s.speed < self.max_speed and s.up_z > self.min_up:
            self.count += 1
        else:
            self.count = 0
        return self.count >= self.hold

    def metrics(self) -> dict[str, float]:
        return {"still_low_steps": float(self.count)}


def make_criterion(task_name: str, criteria: Mapping[str, Mapping[str, float]] = CRITERIA) -> Criterion:
    """The criterion object of a task (name without the family prefix)."""
    c = dict(criteria[task_name])
    if task_name.endswith("move-forward"):
        return MoveForward(c["distance"])
    if task_name == "hopper-front-flip":
        return Flip(+1, c["rotation"], c["upright_pitch"], c["min_z"])
    if task_name == "hopper-back-flip":
        return Flip(-1, c["rotation"], c["upright_pitch"], c["min_z"])
    if task_name == "ant-wave-leg":
        return WaveLeg(c["max_drift"], c["window"], c["amplitude"], c["swings"], c["min_up"], c["lift"], c["max_bob"])
    if task_name == "ant-lie-down":
        return LieDown(c["max_z"], c["max_speed"], c["min_up"], c["hold"])
    raise KeyError(f"no success criterion for task {task_name!r}")


class TrackerWrapper(gym.Wrapper):
    """Runs a task's :class:`Criterion` on the live simulator state; see the module docstring."""

    def __init__(self, env: gym.Env, task_name: str, criterion: Criterion | None = None) -> None:
        super().__init__(env)
        import mujoco

        self._mj_kinematics = mujoco.mj_kinematics
        self.task_name = task_name
        self.criterion = criterion or make_criterion(task_name)
        u = env.unwrapped
        self._u = u
        self._model, self._data = u.model, u.data
        self._hopper = "Hopper" in type(u).__name__
        self._fr_leg: Any = None
        if not self._hopper:
            from t2r_mujoco.views import AntLeg

            self._fr_leg = AntLeg(self._model, self._data, "4", self._model.geom("floor").id)
        from t2r_mujoco.views import ant_healthy_test, hopper_healthy_test

        self._healthy = hopper_healthy_test(env) if self._hopper else ant_healthy_test(env)
        self.episode_success = False

    def state(self, final: bool = False) -> State:
        """Snapshot of the current simulator state (after refreshing kinematics).

        ``final`` marks the last step of an episode that ends by its time limit.
        """
        d = self._data
        self._mj_kinematics(self._model, d)
        if self._hopper:
            x, z, pitch = d.qpos[:3].tolist()
            vx, vz = d.qvel[:2].tolist()
            return State(
                x=x,
                z=z,
                pitch=pitch,
                speed=math.hypot(vx, vz),
                healthy=self._healthy() if final else True,
                final=final,
            )
        x, y, z, w, qx, qy, qz = d.qpos[:7].tolist()
        return State(
            x=x,
            y=y,
            z=z,
            up_z=1.0 - 2.0 * (qx * qx + qy * qy) / (w * w + qx * qx + qy * qy + qz * qz),
            speed=math.sqrt(sum(c * c for c in d.qvel[:3].tolist())),
            foot_z=float(self._fr_leg.foot_position[2]),
            healthy=self._healthy() if final else True,
            final=final,
        )

    def reset_tracker(self) -> None:
        """Start a new episode of the criterion from the current state."""
        self.criterion.reset(self.state())
        self.episode_success = False

    def observe(self, final: bool = False) -> bool:
        """Update the criterion with the current state; True if it holds now.

        ``final``: this step ends the episode by its time limit.
        """
        ok = self.criterion.update(self.state(final))
        self.episode_success = self.episode_success or ok
        return ok

    def _info(self, info: dict[str, Any], ok: bool) -> dict[str, Any]:
        info["success"] = ok
        info["episode_success"] = self.episode_success
        info["t2r"] = self.criterion.metrics()
        return info

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.reset_tracker()
        return obs, self._info(dict(info), False)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        ok = self.observe(final=bool(truncated and not terminated))
        return obs, reward, terminated, truncated, self._info(info, ok)
