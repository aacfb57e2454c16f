"""The four seams of text2reward and the small data models they exchange.

Every plugin — the built-in ones too — implements one of these protocols:

- :class:`EnvAbstraction`: one simulator family (``mujoco``, ``metaworld``, ...).
- :class:`LLMBackend`: something that turns chat messages into replies.
- :class:`Retriever`: a pool of verified (instruction, reward code) pairs.
- :class:`Trainer`: an RL algorithm that trains a policy with a reward.

Nothing in this module imports a heavy dependency. State may be single-env
numpy arrays or batched (vectorised, torch) tensors: ``TaskSpec.batched`` says
which, and the validation and training code adapts to it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

__all__ = [
    "TaskSpec",
    "RewardExample",
    "RetrievedExample",
    "RewardCandidate",
    "ValidationReport",
    "EvalPoint",
    "TrainResult",
    "EnvAbstraction",
    "LLMBackend",
    "Retriever",
    "Trainer",
    "TrainContext",
    "ERROR_TYPES",
]

# The classified error types a reward candidate can fail with. The first four are
# the paper's classes; the rest are ours. See t2r_core.errors for messages.
ERROR_TYPES: tuple[str, ...] = (
    "syntax_or_shape",
    "attribute_hallucination",
    "class_attribute_misuse",
    "wrong_package",
    "forbidden",
    "timeout",
    "non_finite",
    "bad_signature",
    "no_code",
    "runtime_error",
)


@dataclass(frozen=True)
class TaskSpec:
    """One task of an environment family.

    ``id`` is ``family/task-name`` (e.g. ``mujoco/hopper-back-flip``). The
    gymnasium id and kwargs say how the adapter builds the env; adapters may
    ignore them and build the env their own way in ``make_env``.
    """

    id: str
    family: str
    instruction: str
    env_id: str
    success: str  # human-readable success criterion
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    max_episode_steps: int = 1000
    default_trainer: str = "sb3-ppo"
    # trainer name -> hyper-parameter defaults for this task (paper tables)
    trainer_defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    has_oracle: bool = False  # the env's own reward is a meaningful dense reward
    batched: bool = False  # state is a batch of envs (torch tensors), rewards are vectors
    robot: str = ""  # name of the robot, for the prompt's preamble
    action_space: str = ""  # e.g. "Box(-1, 1, (3,))" plus a sentence of meaning
    tags: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The task name without its family prefix."""
        return self.id.split("/", 1)[-1]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["env_kwargs"] = dict(self.env_kwargs)
        d["trainer_defaults"] = {k: dict(v) for k, v in self.trainer_defaults.items()}
        d["tags"] = list(self.tags)
        return d


@dataclass(frozen=True)
class RewardExample:
    """A verified (instruction, reward code) pair for the few-shot pool."""

    instruction: str
    code: str
    task_id: str
    family: str
    provenance: str = "expert"  # "expert", "run:<id>", or free text
    success_rate: float | None = None
    id: str = ""  # stable identifier; defaults to ``provenance:task_id``

    @property
    def key(self) -> str:
        return self.id or f"{self.provenance}:{self.task_id}"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["id"] = self.key
        return d


@dataclass(frozen=True)
class RetrievedExample:
    """A pool entry returned by a query, with its similarity (higher = closer)."""

    example: RewardExample
    score: float


@dataclass
class RewardCandidate:
    """A reward program: its source and where it came from."""

    code: str
    task_id: str
    instruction: str
    origin: str = "llm"  # "llm", "library", "replay", "file", "expert"
    note: str = ""  # e.g. "reused a library reward for <task>" — shown to the user
    iteration: int = 0
    round: int = 0  # repair round that produced it


@dataclass
class ValidationReport:
    """The verdict on one reward candidate.

    ``error_type`` is one of :data:`ERROR_TYPES` or ``None`` when valid.
    ``details`` carries machine-readable extras (closest names, traceback,
    reward statistics on the probed states).
    """

    valid: bool
    error_type: str | None = None
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "error_type": self.error_type,
            "message": self.message,
            "details": self.details,
        }


@dataclass
class EvalPoint:
    """One evaluation of the policy during training."""

    steps: int
    success_rate: float
    mean_reward_return: float  # return under the generated reward
    mean_env_return: float  # return under the env's own reward
    episodes: int = 0


@dataclass
class TrainResult:
    """What a trainer hands back."""

    trainer: str
    seed: int
    steps: int
    curve: list[EvalPoint]
    model_path: Path | None = None
    final_success_rate: float = 0.0
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class EnvAbstraction(Protocol):
    """One simulator family: its tasks, their description, envs and views.

    Optional capabilities (checked with ``hasattr``):

    - ``knowledge(task) -> str``: extra background knowledge for the prompt.
    - ``expert_policy(task) -> Callable[[obs], action] | None``: a scripted expert.
    - ``prompt_extras(task) -> dict[str, str]``: extra template variables.
    """

    family: str

    def tasks(self) -> Sequence[TaskSpec]:
        """The family's tasks. Must be cheap: no simulator import."""
        ...

    def describe(self, task: TaskSpec) -> str:
        """The Pythonic environment abstraction pasted into the prompt."""
        ...

    def make_env(self, task: TaskSpec, *, seed: int | None = None, render_mode: str | None = None) -> Any:
        """A fresh gymnasium env for ``task``, its ``info`` carrying what ``success`` needs."""
        ...

    def view(self, env: Any) -> Any:
        """The run-time ``self`` of reward code: exactly the described attributes, live."""
        ...

    def success(self, env: Any, info: Mapping[str, Any]) -> bool:
        """True when the task's own criterion holds after the last step.

        An episode succeeds when this is true at any step of it.
        """
        ...

    def examples(self) -> Sequence[RewardExample]:
        """Expert rewards for the family's tasks (the few-shot pool's seed)."""
        ...


@runtime_checkable
class LLMBackend(Protocol):
    """Turns chat messages into ``n`` completions."""

    name: str

    def complete(
        self,
        messages: list[dict[str, str]],
        *,
        n: int = 1,
        temperature: float = 0.7,
        max_tokens: int | None = None,
        context: Mapping[str, Any] | None = None,
    ) -> list[str]:
        """Return ``n`` replies. ``context`` holds ``task_id``, ``family``, ``instruction``, ``stage``."""
        ...


@runtime_checkable
class Retriever(Protocol):
    """A pool of verified instruction–reward pairs.

    Optional capability (checked with ``hasattr``):

    - ``rebuild() -> int``: re-seed from the installed adapters' expert rewards
      and re-index everything, keeping entries added from runs; returns the
      entry count. Idempotent.
    """

    name: str

    def add(self, examples: Sequence[RewardExample]) -> int:
        """Add (or replace, by key) examples; return how many were written."""
        ...

    def query(
        self,
        instruction: str,
        k: int = 1,
        *,
        family: str | None = None,
        exclude_task: str | None = None,
    ) -> list[RetrievedExample]:
        """The ``k`` entries nearest to ``instruction``, best first."""
        ...

    def list(self, family: str | None = None) -> list[RewardExample]:
        """Every entry, optionally of one family."""
        ...


@dataclass
class TrainContext:
    """Everything a trainer needs, built by the core for one (task, reward, seed).

    ``make_env(seed)`` returns a gymnasium env already wrapped with the reward
    (its ``info["env_reward"]`` is the env's own reward). ``evaluate(policy,
    steps)`` runs the evaluation episodes and records an :class:`EvalPoint`.
    ``checkpoint_dir`` is where the trainer keeps what it needs to resume.
    """

    task: TaskSpec
    seed: int
    total_steps: int
    hyperparams: dict[str, Any]
    run_dir: Path
    make_env: Callable[..., Any]
    evaluate: Callable[[Callable[[Any], Any], int], EvalPoint]
    eval_every: int
    checkpoint_dir: Path
    checkpoint_every: int = 0
    resume: bool = False
    progress: bool = False
    callbacks: list[Any] = field(default_factory=list)
    log: Callable[[str], None] = print
    device: str = "cpu"  # torch device (config.trainer.device)


@runtime_checkable
class Trainer(Protocol):
    """An RL algorithm."""

    name: str

    def train(self, ctx: TrainContext) -> TrainResult:
        """Train a policy in ``ctx``; evaluate every ``ctx.eval_every`` steps."""
        ...
