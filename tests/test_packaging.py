"""Packaging: the runtime dependencies cover what the package imports, and the env runs with
the runtime dependencies alone (no [dev] extra). The fresh `pip install .` is the slow test."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("dem_core", "undulate_env", "agents")
#: import name -> distribution name, where they differ
DISTRIBUTION = {"yaml": "pyyaml", "stable_baselines3": "stable-baselines3", "PIL": "pillow",
                "distributed": "dask"}  # fmt: skip

#: A step of the env, as a user with a minimal install would run it.
SMOKE = """
import gymnasium as gym
import numpy as np
import undulate_env
env = undulate_env.EpisodeSummary(gym.make("GranularIntruder-v0", max_episode_steps=2))
env.reset(seed=0)
for _ in range(2):
    _, _, _, truncated, info = env.step(np.zeros(1, dtype=np.float32))
assert truncated and "episode_summary" in info
print("env ok", info["dissipated_energy"] > 0)
"""


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _names(requirements: list[str]) -> set[str]:
    return {re.split(r"[\[<>=!~; ]", r, maxsplit=1)[0].lower() for r in requirements}


def _third_party_imports() -> dict[str, str]:
    found: dict[str, str] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in PACKAGES:
                        found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def test_every_import_is_a_runtime_dependency() -> None:
    runtime = _names(_project()["dependencies"])
    missing = {m: where for m, where in _third_party_imports().items()
               if DISTRIBUTION.get(m, m).lower() not in runtime}  # fmt: skip
    assert missing == {}, f"imported but not in [project] dependencies: {missing}"
    assert "rich" in runtime  # SB3's progress bar (undulate train --progress-bar)


def test_env_runs_without_the_dev_extra(tmp_path) -> None:
    """The env with every dev-only distribution made unimportable (a minimal install)."""
    project = _project()
    dev_only = _names(project["optional-dependencies"]["dev"]) - _names(project["dependencies"])
    assert dev_only, "nothing to block"
    blocker = f"""
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {sorted(dev_only)!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (dev-only, blocked)")
sys.meta_path.insert(0, Block())
"""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.setdefault("UNDULATE_CACHE_DIR", str(tmp_path / "cache"))
    res = subprocess.run([sys.executable, "-c", blocker + SMOKE], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "env ok True" in res.stdout


@pytest.mark.slow  # minutes: a fresh venv, then `pip install .` of every runtime dependency
def test_minimal_pip_install_imports_and_runs_the_env(tmp_path) -> None:
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = str(venv / "bin" / "python")
    # the CPU wheel first, as the Makefile does: an unpinned torch would pull CUDA
    subprocess.run([py, "-m", "pip", "install", "--quiet", "torch==2.13.0"], check=True)
    subprocess.run([py, "-m", "pip", "install", "--quiet", str(ROOT)], check=True)
    res = subprocess.run([py, "-c", SMOKE], cwd=tmp_path, capture_output=True, text=True,
                         env={**os.environ, "UNDULATE_CACHE_DIR": str(tmp_path / "cache")},
                         timeout=900)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    out = subprocess.run([str(venv / "bin" / "undulate"), "--version"], capture_output=True,
                         text=True, check=True).stdout  # fmt: skip
    assert out.startswith("undulate 0.")


def test_slow_tests_exist_and_are_selected_by_the_marker() -> None:
    res = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", "slow",
                          "tests/test_packaging.py", "tests/test_kernel_ab.py"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stdout[-2000:]
    assert "test_minimal_pip_install_imports_and_runs_the_env" in res.stdout
    assert "test_kernel_ab_times_each_variant" in res.stdout
