"""Which model strings the backend claims, aliases, the registry, and the light plugin import."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from t2r_litellm.routes import DEFAULT_ALIASES, claims, resolve

from t2r_core.config import load_config
from t2r_core.plugins import Registry

CLAIMED = [
    "gpt-4",
    "gpt-4-0314",
    "gpt-4o-mini",
    "gpt-3.5-turbo",
    "claude-3-5-sonnet-20240620",
    "ollama/codellama",
    "ollama_chat/llama2:7b-chat",
    "hosted_vllm/meta-llama/Llama-2-7b-chat-hf",
    "huggingface/meta-llama/Llama-2-7b-chat-hf",
    "openai/test-model",
    "anthropic/claude-3-haiku-20240307",
    "llama-2-7b-chat",
    "codellama-34b-instruct",
]
NOT_CLAIMED = ["library", "replay", "", "mujoco/hopper-move-forward", "my-model", "openai/", "ollama"]


@pytest.mark.parametrize("model", CLAIMED)
def test_claims(model: str) -> None:
    assert claims(model, {})


@pytest.mark.parametrize("model", NOT_CLAIMED)
def test_does_not_claim(model: str) -> None:
    assert not claims(model, {})


def test_config_aliases_are_claimed() -> None:
    assert claims("my-coder", {"my-coder": "ollama/deepseek-coder"})
    assert resolve("my-coder", {"my-coder": "ollama/deepseek-coder"}).model == "ollama/deepseek-coder"


def test_aliases_from_t2r_toml(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "t2r.toml").write_text('[llm]\nmodel = "my-coder"\n[llm.aliases]\nmy-coder = "ollama/deepseek-coder"\n')
    monkeypatch.chdir(tmp_path)
    assert claims("my-coder")  # the registry's one-argument call reads the config's aliases


def test_builtin_aliases() -> None:
    assert resolve("gpt-4").model == "gpt-4"
    assert resolve("llama-2-7b-chat").model == "ollama_chat/llama2:7b-chat"
    assert resolve("codellama-34b-instruct").model == "ollama_chat/codellama:34b-instruct"
    assert resolve("codellama-34b-instruct").provider == "ollama_chat"
    assert resolve("gpt-4", {"gpt-4": "gpt-4-0314"}).model == "gpt-4-0314"
    assert resolve("claude-3-opus-20240229").provider == "anthropic"
    # chains of aliases are followed, cycles stop
    assert resolve("a", {"a": "b", "b": "ollama/x"}).model == "ollama/x"
    assert resolve("a", {"a": "b", "b": "a"}).model in {"a", "b"}
    assert set(DEFAULT_ALIASES) >= {"gpt-4", "llama-2-7b-chat", "codellama-34b-instruct"}


def test_registry_routes_models_to_litellm() -> None:
    reg = Registry(["t2r_litellm", "t2r_core"])
    for model in ("gpt-4", "ollama/codellama", "openai/test-model", "codellama-34b-instruct"):
        assert reg.llm_backend(model).name == "litellm"
    assert reg.llm_backend("litellm").name == "litellm"
    for builtin in ("library", "replay"):
        if builtin in reg.llm_backends:
            assert reg.llm_backend(builtin).name == builtin


def test_factory_builds_backend_without_importing_litellm() -> None:
    code = (
        "import sys, json\n"
        "from t2r_core.plugins import Registry\n"
        "from t2r_core.config import LLMConfig\n"
        "reg = Registry(['t2r_litellm'])\n"
        "b = reg.llm_backend('ollama/codellama').factory(LLMConfig(model='ollama/codellama'))\n"
        "print(json.dumps([b.model, 'litellm' in sys.modules]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == ["ollama/codellama", False]


def test_env_var_swaps_the_model(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("T2R_LLM__MODEL", "ollama/codellama")
    monkeypatch.setenv("T2R_LLM__API_BASE", "http://127.0.0.1:11434")
    cfg = load_config()
    assert cfg.llm.model == "ollama/codellama" and cfg.llm.api_base == "http://127.0.0.1:11434"


def test_plugins_list_imports_no_litellm(tmp_path: Path) -> None:
    """`t2r plugins list` in a fresh interpreter loads our plugin but never imports litellm."""
    code = (
        "import sys, json\n"
        "from t2r_core.cli import main\n"
        "try:\n"
        "    main(['plugins', 'list', '--json'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "mods = sorted(m for m in sys.modules if m == 'litellm' or m.startswith(('litellm.', 't2r_litellm')))\n"
        "print('MODULES=' + json.dumps(mods), file=sys.stderr)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    plugins = {p["name"]: p for p in json.loads(proc.stdout)}
    assert plugins["t2r_litellm"]["status"] == "ok"
    assert plugins["t2r_litellm"]["registers"]["llm_backends"] == ["litellm"]
    line = [ln for ln in proc.stderr.splitlines() if ln.startswith("MODULES=")][-1]
    mods = json.loads(line[len("MODULES="):])
    assert "t2r_litellm.plugin" in mods
    assert not [m for m in mods if m == "litellm" or m.startswith("litellm.")]
    assert "t2r_litellm.backend" not in mods


def test_make_backend_follows_an_alias_of_the_given_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Aliases from a config the registry cannot see (``t2r --config FILE``) still reach litellm."""
    from t2r_core.config import Config, LLMConfig
    from t2r_core.generation import make_backend

    monkeypatch.chdir(tmp_path)  # no t2r.toml here
    cfg = Config(llm=LLMConfig(model="my-coder", aliases={"my-coder": "ollama_chat/deepseek-coder"}))
    backend = make_backend(cfg)
    assert backend.name == "litellm" and backend.model == "ollama_chat/deepseek-coder"
