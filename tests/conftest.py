"""Shared fixtures. Tests run offline; heavy libraries are configured for it here."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
os.environ.setdefault("LITELLM_OFFLINE_MODE", "true")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
os.environ.setdefault("ANONYMIZED_TELEMETRY", "False")
# Never touch the user's pool in ~/.cache: every test session gets its own store.
os.environ.setdefault("T2R_RETRIEVER__PATH", tempfile.mkdtemp(prefix="t2r-test-pool-"))

REPO = Path(__file__).resolve().parents[1]
EXAMPLE_PLUGIN = REPO / "docs" / "examples" / "t2r-pendulum"


def pip_install_target(project: Path, target: Path) -> Path:
    """Build and install ``project`` (a real pyproject) into ``target`` with pip, offline."""
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-index",
         "--target", str(target), str(project)],
        check=True,
        capture_output=True,
        text=True,
    )
    return target


@pytest.fixture(scope="session")
def example_plugin_path(tmp_path_factory) -> Path:
    """The example third-party plugin installed by pip into its own site dir (real entry points)."""
    return pip_install_target(EXAMPLE_PLUGIN, tmp_path_factory.mktemp("example-plugin-site"))


@pytest.fixture
def with_example_plugin(example_plugin_path, monkeypatch):
    """Make the example plugin importable and discoverable in this process; yields the registry."""
    from t2r_core import plugins

    old = plugins._registry
    monkeypatch.syspath_prepend(str(example_plugin_path))
    plugins.reset_registry()
    yield plugins.get_registry()
    plugins._registry = old  # give back whatever registry the surrounding fixtures had


def run_t2r(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None, pythonpath: list[Path] = (),
            timeout: float = 120) -> subprocess.CompletedProcess:
    """Run the real ``t2r`` CLI in a subprocess."""
    e = dict(os.environ)
    if pythonpath:
        e["PYTHONPATH"] = os.pathsep.join([*map(str, pythonpath), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    if env:
        e.update(env)
    return subprocess.run(
        [sys.executable, "-m", "t2r_core", *args], capture_output=True, text=True, env=e, cwd=cwd, timeout=timeout
    )
