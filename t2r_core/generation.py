"""Reward generation: prompts, LLM backends, validation and the repair loop.

The public API::

    from t2r_core.generation import build_prompt, generate, validate, Feedback

    messages = build_prompt("pendulum/swing-up", config=cfg)          # chat messages
    report = validate(code, "pendulum/swing-up", config=cfg)          # ValidationReport
    result = generate("pendulum/swing-up", config=cfg, out_dir="out")  # GenerationResult

Prompts follow the appendix of the Text2Reward paper: expert preamble (robot,
action space), the typical parts of a reward, the environment abstraction,
additional knowledge, optional few-shot examples, the instruction and the
three steps. They are rendered from the files in ``t2r_core/templates/``
with :class:`string.Template`; adapters add variables with an optional
``prompt_extras(task) -> dict`` and knowledge with ``knowledge(task)``.

``generate`` asks the backend, extracts the code, validates it (static checks,
then the sandboxed probe) and, on an error, sends the code, the classified
error and the trimmed traceback back with the error-fix prompt, up to
``config.llm.max_repairs`` rounds. Every round is recorded.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any

from t2r_core import checks
from t2r_core.config import Config
from t2r_core.errors import RewardCodeError
from t2r_core.protocols import (
    LLMBackend,
    RetrievedExample,
    Retriever,
    RewardCandidate,
    RewardExample,
    TaskSpec,
    ValidationReport,
)
from t2r_core.sandbox import sandbox_session
from t2r_core.sandbox import shutdown_workers as shutdown_sandbox

__all__ = [
    "Feedback",
    "GenerationRound",
    "GenerationResult",
    "build_prompt",
    "render_prompt",
    "error_fix_message",
    "make_backend",
    "make_retriever",
    "validate",
    "generate",
    "resolve_task",
    "load_template",
    "sandbox_session",
    "shutdown_sandbox",
]


# ----------------------------------------------------------------------------- data
@dataclass
class Feedback:
    """What the next prompt learns from the last iteration (paper: previous code, what was seen, feedback)."""

    previous_code: str
    description: str = ""
    text: str = ""


@dataclass
class GenerationRound:
    """One reply of the LLM and its verdict."""

    round: int
    stage: str  # "generate" or "repair"
    index: int  # which of the n completions
    messages: list[dict[str, str]]
    reply: str
    code: str | None
    report: ValidationReport
    model: str
    latency_s: float
    # tokens, cost_usd, latency of the backend call that produced this reply (backends with ``last_call.usage``);
    # set on the call's first reply only (index 0), so that summing over rounds counts each call once
    usage: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "round": self.round,
            "stage": self.stage,
            "index": self.index,
            "model": self.model,
            "latency_s": self.latency_s,
            "usage": self.usage,
            "messages": self.messages,
            "reply": self.reply,
            "code": self.code,
            "report": self.report.to_dict(),
        }


@dataclass
class GenerationResult:
    """The outcome of :func:`generate`: the final candidate (``None`` if no round produced a valid reward)."""

    candidate: RewardCandidate | None
    report: ValidationReport
    rounds: list[GenerationRound]
    prompt: str
    messages: list[dict[str, str]]
    backend: str
    note: str = ""

    @property
    def valid(self) -> bool:
        return self.candidate is not None and self.report.valid

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "backend": self.backend,
            "note": self.note,
            "candidate": asdict(self.candidate) if self.candidate else None,
            "report": self.report.to_dict(),
            "rounds": [
                {
                    "round": r.round,
                    "stage": r.stage,
                    "index": r.index,
                    "model": r.model,
                    "latency_s": r.latency_s,
                    "error_type": r.report.error_type,
                    "message": r.report.message,
                }
                for r in self.rounds
            ],
        }


# ----------------------------------------------------------------------------- templates
@cache
def load_template(name: str) -> str:
    """The text of ``t2r_core/templates/<name>``."""
    return (resources.files("t2r_core") / "templates" / name).read_text(encoding="utf-8")


def _render(name: str, variables: Mapping[str, Any]) -> str:
    return Template(load_template(name)).safe_substitute({k: "" if v is None else str(v) for k, v in variables.items()})


def _bullets_to_numbers(text: str, start: int = 1) -> list[str]:
    items = [line[2:].strip() for line in text.splitlines() if line.startswith("- ")]
    return [f"{i}. {item}" for i, item in enumerate(items, start)]


def resolve_task(task: str | TaskSpec) -> tuple[TaskSpec, Any]:
    """``(TaskSpec, EnvAbstraction)`` for a task id or spec."""
    from t2r_core.plugins import get_registry

    reg = get_registry()
    if isinstance(task, TaskSpec):
        try:
            return task, reg.env(task.family)
        except Exception:
            return reg.task(task.id)
    return reg.task(str(task))


def _root_name(description: str) -> str:
    try:
        from t2r_core.abstraction import parse_description

        return parse_description(description).root
    except Exception:
        return "the last class"


def _allowed_imports(task: TaskSpec) -> str:
    mods = [m for m in checks.ALLOWED_MODULES if m not in {"typing", "__future__"}]
    if task.batched:
        mods += list(checks.BATCHED_MODULES)
    return ", ".join(mods)


def _examples(
    few_shot: int | Sequence[RewardExample | RetrievedExample] | None,
    spec: TaskSpec,
    instruction: str,
    config: Config,
    retriever: Retriever | None,
) -> list[RewardExample]:
    if few_shot is None:
        few_shot = config.retriever.k
    if isinstance(few_shot, int):
        if few_shot <= 0:
            return []
        retriever = retriever or make_retriever(config)
        hits = retriever.query(instruction, few_shot, family=spec.family, exclude_task=spec.id)
        return [h.example for h in hits]
    out = []
    for e in few_shot:
        out.append(e.example if isinstance(e, RetrievedExample) else e)
    return out


def build_prompt(
    task: str | TaskSpec,
    *,
    config: Config,
    instruction: str | None = None,
    few_shot: int | Sequence[RewardExample | RetrievedExample] | None = None,
    retriever: Retriever | None = None,
    feedback: Feedback | None = None,
) -> list[dict[str, str]]:
    """The chat messages (system + user) asking for a reward for ``task``.

    ``few_shot``: ``None`` uses ``config.retriever.k`` (paper: 1), an int asks
    the retriever for that many examples (the task's own entry excluded), a
    sequence gives them explicitly.
    """
    spec, abst = resolve_task(task)
    instruction = instruction or spec.instruction
    description = abst.describe(spec).rstrip("\n")
    knowledge = _bullets_to_numbers(load_template("knowledge.md"))
    extra_knowledge = abst.knowledge(spec) if hasattr(abst, "knowledge") else ""
    if extra_knowledge:
        lines = [ln.strip() for ln in str(extra_knowledge).strip().splitlines() if ln.strip()]
        lines = [ln[2:] if ln.startswith("- ") else ln for ln in lines]
        knowledge += [f"{i}. {ln}" for i, ln in enumerate(lines, len(knowledge) + 1)]
    examples = _examples(few_shot, spec, instruction, config, retriever)
    few_shot_text = ""
    if examples:
        blocks = [
            _render("few_shot_example.md", {"instruction": e.instruction, "code": e.code.strip("\n")}) for e in examples
        ]
        few_shot_text = _render("few_shot.md", {"examples": "\n".join(blocks)})
    variables: dict[str, Any] = {
        "robot": spec.robot or "a robot",
        "action_space": spec.action_space or "given by the environment",
        "reward_parts": "\n".join(_bullets_to_numbers(load_template("reward_parts.md"))),
        "abstraction": description,
        "root": _root_name(description),
        "knowledge": "\n".join(knowledge),
        "few_shot": few_shot_text,
        "instruction": instruction,
        "allowed_imports": _allowed_imports(spec),
        "task_id": spec.id,
        "family": spec.family,
    }
    if hasattr(abst, "prompt_extras"):
        extras = abst.prompt_extras(spec) or {}
        variables.update({str(k): v for k, v in extras.items()})
    user = _render("prompt.md", variables)
    if feedback is not None:
        user = user.rstrip("\n") + _render(
            "feedback.md",
            {
                "previous_code": feedback.previous_code.strip("\n"),
                "description": feedback.description or "(no description)",
                "feedback": feedback.text or "(none)",
            },
        )
    system = _render("system.md", variables).strip()
    return [{"role": "system", "content": system}, {"role": "user", "content": user.strip("\n") + "\n"}]


def render_prompt(messages: Sequence[Mapping[str, str]]) -> str:
    """Messages as one markdown text (what ``t2r prompt`` prints and ``prompt.md`` holds)."""
    return "\n".join(f"## {m['role']}\n\n{m['content'].rstrip()}\n" for m in messages)


_HINTS = {
    "syntax_or_shape": "Check the Python syntax and the shapes of the arrays (see the types in the abstraction); "
    "the function must return one float.",
    "attribute_hallucination": "Use only attributes and methods that the environment abstraction lists.",
    "class_attribute_misuse": "Reach each attribute through the object of the class that declares it.",
    "wrong_package": "Use only the allowed imports and functions that exist in them.",
    "forbidden": "Reward code may not touch files, processes, the network or Python internals; compute the reward "
    "from `self` and `action` only.",
    "timeout": "Each call must be fast (it runs every environment step): no loops that may not end, no heavy "
    "computation.",
    "non_finite": "Guard divisions, logarithms and exponentials (e.g. add 1e-8, np.clip) so the reward stays finite.",
    "bad_signature": "Define exactly one module-level `def compute_dense_reward(self, action) -> float`.",
    "no_code": "Answer with one ```python block.",
    "runtime_error": "Fix the cause of the exception shown above.",
}


def error_fix_message(code: str, report: ValidationReport, task: TaskSpec) -> str:
    """The user message that asks the LLM to fix ``code`` (the error-fix template)."""
    tb = report.details.get("traceback") or ""
    return _render(
        "error_fix.md",
        {
            "error_type": report.error_type,
            "message": report.message,
            "traceback": f"```\n{tb.strip()}\n```\n" if tb else "",
            "code": (code or "").strip("\n") or "# (no code was found in your reply)",
            "hint": _HINTS.get(report.error_type or "", ""),
            "allowed_imports": _allowed_imports(task),
        },
    )


# ----------------------------------------------------------------------------- backends and retrievers
def make_retriever(config: Config) -> Retriever:
    """The configured retriever; ``auto`` is ``chroma`` when registered, else ``lexical``."""
    from t2r_core.plugins import get_registry

    reg = get_registry()
    name = config.retriever.name
    if name == "auto":
        name = "chroma" if "chroma" in reg.retrievers else "lexical"
    return reg.retriever(name).factory(config.retriever)


def make_backend(config: Config) -> LLMBackend:
    """The backend for ``config.llm.model`` (by name, or the plugin that claims the model string)."""
    from t2r_core.errors import UnknownNameError
    from t2r_core.plugins import get_registry

    registry = get_registry()
    try:
        reg = registry.llm_backend(config.llm.model)
    except UnknownNameError:
        # an alias of this config (llm.aliases, e.g. from --config FILE): the backend that claims its target
        target = config.llm.aliases.get(config.llm.model)
        if not target:
            raise
        reg = registry.llm_backend(target)
    backend = reg.factory(config.llm)
    if hasattr(backend, "bind"):
        backend.bind(config=config)
    return backend


# ----------------------------------------------------------------------------- validation
def validate(code: str, task: str | TaskSpec, *, config: Config) -> ValidationReport:
    """Check ``code`` statically, then probe it in the sandbox on ``config.validation.n_states`` env states."""
    spec, abst = resolve_task(task)
    started = time.perf_counter()
    try:
        checked = checks.check_code(code, batched=spec.batched)
        from t2r_core.rewardfn import _parse_abstraction

        parsed = _parse_abstraction(abst.describe(spec))
        if parsed is not None:
            checks.check_attributes(checked, parsed)
    except RewardCodeError as exc:
        details = {k: v for k, v in exc.details.items() if k != "error_type"}
        details["stage"] = "static"
        return ValidationReport(False, exc.error_type, exc.reason, details)
    from t2r_core.sandbox import get_worker

    v = config.validation
    worker = get_worker(memory_mb=v.memory_mb, cpu_seconds=v.cpu_seconds)
    report = worker.validate(code, spec.id, n_states=v.n_states, call_timeout=v.call_timeout)
    report.details.setdefault("stage", "probe")
    report.details["validate_s"] = round(time.perf_counter() - started, 4)
    return report


# ----------------------------------------------------------------------------- generation
def _origin(backend_name: str) -> str:
    return {"library": "library", "replay": "replay"}.get(backend_name, "llm")


def _write_outputs(out: Path, result: GenerationResult) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "prompt.md").write_text(result.prompt)
    replies = []
    for r in result.rounds:
        verdict = "valid" if r.report.valid else f"{r.report.error_type}: {r.report.message}"
        replies.append(
            f"## round {r.round} ({r.stage}), reply {r.index} — {r.model}, {r.latency_s:.2f} s\n\n{r.reply.rstrip()}\n\n"
            f"**verdict:** {verdict}\n"
        )
    if result.note:
        replies.insert(0, f"> {result.note}\n")
    (out / "reply.md").write_text("\n".join(replies))
    if result.candidate is not None:
        (out / "reward.py").write_text(result.candidate.code)
    elif result.rounds and result.rounds[-1].code:
        (out / "reward.py").write_text(result.rounds[-1].code or "")
    (out / "validation.json").write_text(json.dumps(result.report.to_dict(), indent=2, default=str))
    with (out / "transcript.jsonl").open("w") as f:
        for r in result.rounds:
            f.write(
                json.dumps(
                    {
                        "round": r.round,
                        "stage": r.stage,
                        "index": r.index,
                        "model": r.model,
                        "latency_s": round(r.latency_s, 4),
                        **({"usage": r.usage} if r.usage else {}),
                        "messages": r.messages,
                        "reply": r.reply,
                        "valid": r.report.valid,
                        "error_type": r.report.error_type,
                        "message": r.report.message,
                    },
                    default=str,
                )
                + "\n"
            )


def generate(
    task: str | TaskSpec,
    *,
    config: Config,
    instruction: str | None = None,
    few_shot: int | Sequence[RewardExample | RetrievedExample] | None = None,
    backend: LLMBackend | None = None,
    retriever: Retriever | None = None,
    feedback: Feedback | None = None,
    out_dir: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> GenerationResult:
    """Ask the LLM for a reward, validate it, repair it on errors; see the module docstring."""
    spec, _abst = resolve_task(task)
    instruction = instruction or spec.instruction
    say = log or (lambda _msg: None)
    backend = backend or make_backend(config)
    name = getattr(backend, "name", type(backend).__name__)
    uses_library = name == "library"
    if uses_library and few_shot is None:
        few_shot = 0  # the library answers from the pool itself; few-shot examples would not be read
    k = few_shot if isinstance(few_shot, int) else (config.retriever.k if few_shot is None else 0)
    if retriever is None and (uses_library or k > 0):
        retriever = make_retriever(config)
    if hasattr(backend, "bind"):
        backend.bind(config=config, retriever=retriever)
    messages = build_prompt(
        spec, config=config, instruction=instruction, few_shot=few_shot, retriever=retriever, feedback=feedback
    )
    prompt = render_prompt(messages)
    rounds: list[GenerationRound] = []
    conversation = list(messages)
    candidate: RewardCandidate | None = None
    final: ValidationReport | None = None
    notes: list[str] = []
    for rnd in range(config.llm.max_repairs + 1):
        stage = "generate" if rnd == 0 else "repair"
        context = {
            "task_id": spec.id,
            "family": spec.family,
            "instruction": instruction,
            "stage": stage,
            "round": rnd,
        }
        say(f"[{spec.id}] round {rnd} ({stage}): asking {name}")
        t0 = time.perf_counter()
        replies = backend.complete(
            conversation,
            n=config.llm.n,
            temperature=config.llm.temperature,
            max_tokens=config.llm.max_tokens,
            context=context,
        )
        latency = time.perf_counter() - t0
        note = getattr(backend, "last_note", "") or ""
        if note and note not in notes:
            notes.append(note)
            say(note)
        model = getattr(backend, "last_model", None) or config.llm.model
        call_usage = getattr(getattr(backend, "last_call", None), "usage", None)
        first_failure: tuple[str, str | None, ValidationReport] | None = None
        for j, reply in enumerate(replies or [""]):
            try:
                code: str | None = _extract(reply)
                report = validate(code, spec, config=config)
            except RewardCodeError as exc:
                code = None
                details = {k: v for k, v in exc.details.items() if k != "error_type"}
                report = ValidationReport(False, exc.error_type, exc.reason, details)
            rounds.append(
                GenerationRound(
                    rnd, stage, j, [dict(m) for m in conversation], reply, code, report, model, latency,
                    usage=dict(call_usage) if isinstance(call_usage, Mapping) and j == 0 else None,
                )
            )
            verdict = "valid" if report.valid else f"{report.error_type}: {report.message.splitlines()[0][:160]}"
            say(f"[{spec.id}] round {rnd} reply {j}: {verdict}")
            if report.valid and code is not None:
                candidate = RewardCandidate(
                    code=code,
                    task_id=spec.id,
                    instruction=instruction,
                    origin=_origin(name),
                    note=note,
                    round=rnd,
                )
                final = report
                break
            if first_failure is None:
                first_failure = (reply, code, report)
        if candidate is not None or first_failure is None:
            break
        final = first_failure[2]
        if rnd == config.llm.max_repairs:
            break
        reply, code, report = first_failure
        conversation = conversation + [
            {"role": "assistant", "content": reply},
            {"role": "user", "content": error_fix_message(code or "", report, spec)},
        ]
    assert final is not None
    result = GenerationResult(
        candidate=candidate,
        report=final,
        rounds=rounds,
        prompt=prompt,
        messages=messages,
        backend=name,
        note="; ".join(notes),
    )
    if out_dir is not None:
        _write_outputs(Path(out_dir), result)
    return result


def _extract(reply: str) -> str:
    from t2r_core.extract import extract_code

    return extract_code(reply)
