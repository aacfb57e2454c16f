"""The reward wrapper: the generated reward replaces the env's own.

:class:`RewardWrapper` is a :class:`gymnasium.Wrapper`. It builds the adapter's
view of the env once (``abstraction.view(env)``) and keeps it as long as the
env lives, so reward code that keeps state on ``self`` (``self.last_angle =
...``) sees it on the next step. After every step it

- keeps the env's own reward in ``info["env_reward"]`` (oracle curves),
- calls the reward ``(view, action)`` and returns its value as the reward,
- puts the reward's named terms in ``info["reward_terms"]`` when it returns any.

``reward=None`` (or the string ``"oracle"``) keeps the env's reward.

A reward that raises, returns something that is not a number, or a number that
is not finite stops training with a classified
:class:`~t2r_core.errors.RewardCodeError`; the caller records it.
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym

from t2r_core.errors import RewardCodeError

__all__ = ["RewardWrapper", "RewardFn", "load_reward", "classify_exception"]

RewardFn = Callable[[Any, Any], Any]


def classify_exception(exc: BaseException) -> str:
    """The :data:`~t2r_core.protocols.ERROR_TYPES` class of an exception raised by reward code."""
    if isinstance(exc, RewardCodeError):
        return exc.error_type
    if isinstance(exc, AttributeError):
        return "attribute_hallucination"
    if isinstance(exc, (ImportError, ModuleNotFoundError)):
        return "wrong_package"
    if isinstance(exc, (SyntaxError,)):
        return "syntax_or_shape"
    if isinstance(exc, (ValueError, IndexError)) and ("shape" in str(exc) or "broadcast" in str(exc)):
        return "syntax_or_shape"
    if isinstance(exc, TimeoutError):
        return "timeout"
    return "runtime_error"


def _as_reward(value: Any) -> tuple[float, dict[str, float] | None]:
    """Split a reward's return value into (float, terms)."""
    terms = None
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], Mapping):
        value, terms = value
    try:
        r = float(value)
    except (TypeError, ValueError) as exc:
        raise RewardCodeError(
            "syntax_or_shape",
            f"the reward must return a float (or (float, dict)); got {type(value).__name__}: {exc}",
        ) from None
    if terms is not None:
        terms = {str(k): float(v) for k, v in terms.items()}
    return r, terms


class RewardWrapper(gym.Wrapper):
    """Replace the env's reward with ``reward(view, action)``.

    ``abstraction`` is the task's :class:`~t2r_core.protocols.EnvAbstraction`;
    its ``view(env)`` is called once here. ``reward`` is a callable
    ``(view, action) -> float | (float, dict)`` (a compiled
    :class:`~t2r_core.rewardfn.RewardFunction`), or ``None`` / ``"oracle"`` to
    keep the env's own reward.
    """

    def __init__(
        self, env: gym.Env, abstraction: Any, reward: RewardFn | str | None = None, *, batched: bool | None = None
    ) -> None:
        super().__init__(env)
        if isinstance(reward, str):
            if reward != "oracle":
                raise ValueError(f"reward must be a callable, None or 'oracle'; got {reward!r}")
            reward = None
        self.abstraction = abstraction
        self.reward_fn: RewardFn | None = reward
        self.view = abstraction.view(env) if reward is not None else None
        self.last_terms: dict[str, float] | None = None
        # batched families (a vector of envs, torch tensors): the reward is one value per env
        self.batched = bool(getattr(reward, "batched", False)) if batched is None else batched

    def step(self, action: Any):
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["env_reward"] = env_reward if self.batched else float(env_reward)
        if self.reward_fn is None:
            return obs, env_reward, terminated, truncated, info
        try:
            value = self.reward_fn(self.view, action)
            if self.batched:  # the compiled reward checked shape and finiteness already
                if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], Mapping):
                    value, terms_b = value
                    info["reward_terms"] = dict(terms_b)
                else:
                    terms_b = getattr(self.reward_fn, "last_terms", None)
                    if terms_b:
                        info["reward_terms"] = dict(terms_b)
                return obs, value, terminated, truncated, info
            reward, terms = _as_reward(value)
        except RewardCodeError:
            raise
        except Exception as exc:
            tb = traceback.format_exc(limit=-3)
            raise RewardCodeError(
                classify_exception(exc),
                f"the reward raised {type(exc).__name__} during training: {exc}",
                traceback=tb,
            ) from exc
        if terms is None:
            terms = getattr(self.reward_fn, "last_terms", None)
        if not math.isfinite(reward):
            raise RewardCodeError("non_finite", f"the reward returned {reward} during training", terms=terms)
        if terms:
            info["reward_terms"] = dict(terms)
        self.last_terms = terms
        return obs, reward, terminated, truncated, info


def load_reward(
    code: str, *, batched: bool = False, call_timeout: float | None = None, abstraction: Any = None,
    capture_terms: bool = False,
) -> RewardFn:
    """Compile reward source with the core's sandboxed compiler (``t2r_core.rewardfn``).

    ``call_timeout=None`` uses the compiler's default; ``abstraction`` (the
    task's description text) makes attribute errors name the valid names.
    """
    from t2r_core.rewardfn import compile_reward

    kwargs: dict[str, Any] = {"batched": batched, "abstraction": abstraction}
    if capture_terms:  # the reward's scalar locals as named terms (t2r_core.rewardfn.compile_reward)
        kwargs["capture_terms"] = True
    if call_timeout is not None:
        kwargs["call_timeout"] = call_timeout
    return compile_reward(code, **kwargs)
