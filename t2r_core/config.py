"""Configuration: ``t2r.toml`` < ``T2R_<SECTION>__<KEY>`` env vars < CLI flags.

The file is ``./t2r.toml`` unless ``--config PATH`` (or ``T2R_CONFIG``) names
another. Every key is validated; a bad value raises :class:`ConfigError`
naming the key and what is allowed (the CLI exits with code 2).
"""

from __future__ import annotations

import json
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from t2r_core.errors import ConfigError

__all__ = [
    "LLMConfig",
    "RetrieverConfig",
    "TrainerConfig",
    "ValidationConfig",
    "Config",
    "load_config",
    "CONFIG_FILENAME",
]

CONFIG_FILENAME = "t2r.toml"
ENV_PREFIX = "T2R_"


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class LLMConfig(_Section):
    """Which LLM writes the reward, and how it is asked."""

    model: str = Field("library", description="backend name or litellm model string (gpt-4, ollama/codellama, ...)")
    temperature: float = Field(0.7, ge=0.0, le=2.0, description="sampling temperature (paper: 0.7)")
    n: int = Field(1, ge=1, le=32, description="completions per request")
    max_tokens: int | None = Field(2048, ge=1, description="completion token limit")
    timeout: float = Field(120.0, gt=0, description="seconds per request")
    api_base: str | None = Field(None, description="provider base URL (Ollama, vLLM, TGI, OpenAI-compatible)")
    api_key_env: str | None = Field(None, description="env var holding the API key")
    max_retries: int = Field(3, ge=0, le=20, description="our retries on rate limits, 5xx, timeouts")
    max_repairs: int = Field(3, ge=0, le=20, description="execution-feedback repair rounds")
    aliases: dict[str, str] = Field(default_factory=dict, description="short name -> litellm route")
    record: str | None = Field(None, description="write a replayable session file here")
    replay: str | None = Field(None, description="session file for the replay backend")
    replay_lenient: bool = Field(False, description="replay: match prompts loosely")


class RetrieverConfig(_Section):
    """The few-shot pool."""

    name: str = Field("auto", description="retriever name; 'auto' = chroma if installed, else lexical")
    k: int = Field(1, ge=0, le=16, description="few-shot examples per prompt (paper: 1)")
    path: str | None = Field(None, description="store directory (default: ~/.cache/text2reward/pool)")
    embedding_model: str | None = Field(None, description="sentence-transformers model name or path")


class TrainerConfig(_Section):
    """How policies are trained and evaluated."""

    name: str | None = Field(None, description="trainer name; default: the task's own default")
    total_steps: int | None = Field(None, ge=1, description="environment steps per seed; default: the task's")
    seeds: list[int] = Field(default_factory=lambda: [0], min_length=1, description="training seeds")
    hyperparams: dict[str, Any] = Field(default_factory=dict, description="overrides of the task's defaults")
    eval_every: int | None = Field(None, ge=1, description="steps between evaluations")
    eval_episodes: int = Field(5, ge=1, le=1000, description="episodes per evaluation")
    checkpoint_every: int | None = Field(None, ge=1, description="steps between checkpoints")
    video: bool = Field(True, description="record a rollout video of the final policy")
    video_every: int | None = Field(None, ge=1, description="also record a video every N steps during training")
    device: Literal["cpu", "cuda", "auto"] = Field("cpu", description="torch device")


class ValidationConfig(_Section):
    """The sandboxed probe of reward candidates."""

    n_states: int = Field(16, ge=1, le=10000, description="sampled states the reward is run on")
    call_timeout: float = Field(1.0, gt=0, description="seconds per reward call")
    cpu_seconds: int = Field(30, ge=1, description="CPU-second limit of the sandbox process")
    memory_mb: int = Field(4096, ge=256, description="address-space limit of the sandbox process (MiB)")


class Config(_Section):
    """The whole configuration."""

    runs_dir: str = Field("runs", description="where runs are stored")
    llm: LLMConfig = Field(default_factory=LLMConfig)
    retriever: RetrieverConfig = Field(default_factory=RetrieverConfig)
    trainer: TrainerConfig = Field(default_factory=TrainerConfig)
    validation: ValidationConfig = Field(default_factory=ValidationConfig)
    plugins: dict[str, dict[str, Any]] = Field(default_factory=dict, description="per-plugin options")

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json")


_SECTIONS = {"llm", "retriever", "trainer", "validation", "plugins"}


def _deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def _parse_env_value(raw: str) -> Any:
    """Env values are JSON when they parse as JSON (numbers, lists, bools), else strings."""
    try:
        return json.loads(raw)
    except (ValueError, TypeError):
        if raw.lower() in {"true", "false"}:
            return raw.lower() == "true"
        if "," in raw and all(p.strip().lstrip("-").isdigit() for p in raw.split(",")):
            return [int(p) for p in raw.split(",")]
        return raw


def _from_env(environ: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, raw in environ.items():
        if not key.startswith(ENV_PREFIX) or "__" not in key:
            if key == ENV_PREFIX + "RUNS_DIR":
                out["runs_dir"] = raw
            continue
        parts = key[len(ENV_PREFIX) :].lower().split("__")
        if parts[0] not in _SECTIONS:
            continue
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = _parse_env_value(raw)
    return out


def _format_error(exc: ValidationError, sources: Mapping[str, str]) -> str:
    lines = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"])
        src = sources.get(key.split(".")[0], "config")
        allowed = _allowed_for(err)
        got = err.get("input")
        msg = f"{key}: {err['msg']}"
        if got is not None and err["type"] != "extra_forbidden":
            msg += f" (got {got!r})"
        if err["type"] == "extra_forbidden":
            msg = f"{key}: unknown key"
            parent = err["loc"][:-1]
            known = _known_keys(parent)
            if known:
                msg += f"; allowed keys: {', '.join(known)}"
        elif allowed:
            msg += f"; allowed: {allowed}"
        lines.append(f"{msg} [from {src}]")
    return "invalid configuration:\n  " + "\n  ".join(lines)


def _allowed_for(err: Mapping[str, Any]) -> str:
    ctx = err.get("ctx") or {}
    if "expected" in ctx:
        return str(ctx["expected"])
    for k, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
        if k in ctx:
            return f"a number {sym} {ctx[k]}"
    return ""


def _known_keys(loc: tuple[Any, ...]) -> list[str]:
    model: type[BaseModel] = Config
    for part in loc:
        field = model.model_fields.get(str(part))
        ann = getattr(field, "annotation", None) if field else None
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
        else:
            return []
    return sorted(model.model_fields)


def load_config(
    path: str | os.PathLike[str] | None = None,
    *,
    overrides: Mapping[str, Any] | None = None,
    environ: Mapping[str, str] | None = None,
    cwd: str | os.PathLike[str] | None = None,
) -> Config:
    """Load the configuration.

    ``overrides`` are CLI flags as a nested dict (``{"llm": {"model": "gpt-4"}}``);
    ``None`` values are ignored so unset flags do not override.
    """
    environ = os.environ if environ is None else environ
    sources: dict[str, str] = {}
    data: dict[str, Any] = {}
    explicit = path is not None or bool(environ.get("T2R_CONFIG"))
    cfg_path = Path(path or environ.get("T2R_CONFIG") or Path(cwd or os.getcwd()) / CONFIG_FILENAME)
    if cfg_path.exists():
        try:
            data = tomllib.loads(cfg_path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{cfg_path}: not valid TOML: {exc}", path=str(cfg_path)) from None
        for k in data:
            sources[k] = str(cfg_path)
    elif explicit:
        raise ConfigError(f"config file {cfg_path} does not exist", path=str(cfg_path))
    env_data = _from_env(environ)
    for k in env_data:
        sources[k] = "environment (T2R_*)"
    data = _deep_merge(data, env_data)
    if overrides:
        flat = _drop_none(overrides)
        for k in flat:
            sources[k] = "command line"
        data = _deep_merge(data, flat)
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_error(exc, sources)) from None


def _drop_none(d: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            sub = _drop_none(v)
            if sub:
                out[k] = sub
        elif v is not None:
            out[k] = v
    return out


def default_pool_path() -> Path:
    """Where the few-shot pool lives unless ``retriever.path`` says otherwise."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "text2reward" / "pool"
