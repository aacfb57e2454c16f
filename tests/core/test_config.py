"""Config precedence (file < env < flag) and clear errors with exit code 2."""

from __future__ import annotations

import json

import pytest

from t2r_core.config import load_config
from t2r_core.errors import ConfigError
from tests.conftest import run_t2r


def test_defaults_follow_the_paper(tmp_path):
    cfg = load_config(cwd=tmp_path, environ={})
    assert cfg.llm.temperature == 0.7
    assert cfg.retriever.k == 1
    assert cfg.llm.model == "library"
    assert cfg.llm.max_repairs == 3


def test_precedence_file_env_flag(tmp_path):
    (tmp_path / "t2r.toml").write_text('[llm]\nmodel = "from-file"\ntemperature = 0.2\n[trainer]\nseeds = [4]\n')
    cfg = load_config(cwd=tmp_path, environ={})
    assert (cfg.llm.model, cfg.llm.temperature, cfg.trainer.seeds) == ("from-file", 0.2, [4])
    env = {"T2R_LLM__MODEL": "from-env", "T2R_TRAINER__SEEDS": "0,1,2"}
    cfg = load_config(cwd=tmp_path, environ=env)
    assert (cfg.llm.model, cfg.llm.temperature, cfg.trainer.seeds) == ("from-env", 0.2, [0, 1, 2])
    cfg = load_config(cwd=tmp_path, environ=env, overrides={"llm": {"model": "from-flag", "n": None}})
    assert cfg.llm.model == "from-flag" and cfg.llm.n == 1


def test_precedence_through_the_cli(tmp_path):
    (tmp_path / "t2r.toml").write_text('[llm]\nmodel = "from-file"\n')
    show = lambda *a, **kw: json.loads(run_t2r("config", "show", "--json", *a, cwd=tmp_path, **kw).stdout)  # noqa: E731
    assert show()["llm"]["model"] == "from-file"
    assert show(env={"T2R_LLM__MODEL": "from-env"})["llm"]["model"] == "from-env"
    assert show("--llm", "from-flag", env={"T2R_LLM__MODEL": "from-env"})["llm"]["model"] == "from-flag"
    assert show("--set", "retriever.k=3")["retriever"]["k"] == 3
    other = tmp_path / "other.toml"
    other.write_text("[retriever]\nk = 2\n")
    res = run_t2r("--config", str(other), "config", "show", "--json", cwd=tmp_path)
    assert json.loads(res.stdout)["retriever"]["k"] == 2


@pytest.mark.parametrize(
    ("content", "env", "needle"),
    [
        ("[llm]\ntemperature = 5\n", {}, "llm.temperature"),
        ("[llm]\ntemprature = 0.5\n", {}, "allowed keys:"),
        ("[retriever]\nk = -1\n", {}, "retriever.k"),
        ("", {"T2R_TRAINER__SEEDS": "abc"}, "trainer.seeds"),
        ("[llm\n", {}, "not valid TOML"),
    ],
)
def test_invalid_config_names_the_key_and_exits_2(tmp_path, content, env, needle):
    (tmp_path / "t2r.toml").write_text(content)
    with pytest.raises(ConfigError) as exc:
        load_config(cwd=tmp_path, environ=env)
    assert needle in str(exc.value)
    res = run_t2r("config", "show", cwd=tmp_path, env=env)
    assert res.returncode == 2
    assert needle in res.stderr


def test_error_says_where_the_bad_value_came_from(tmp_path):
    with pytest.raises(ConfigError, match=r"llm.temperature.*<= 2.*\[from environment"):
        load_config(cwd=tmp_path, environ={"T2R_LLM__TEMPERATURE": "9"})


def test_missing_explicit_config_file_is_an_error(tmp_path):
    res = run_t2r("--config", str(tmp_path / "nope.toml"), "config", "show")
    assert res.returncode == 2
    assert "does not exist" in res.stderr


def test_bad_set_flag(tmp_path):
    res = run_t2r("config", "show", "--set", "llm.model", cwd=tmp_path)
    assert res.returncode == 2 and "KEY=VALUE" in res.stderr
