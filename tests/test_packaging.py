"""Packaging: the runtime dependencies cover what the package imports, the env runs with the
runtime dependencies alone (no [dev] extra), and every dependency has a lower bound. The slow
tests install into fresh venvs: `pip install .` as a user would (the bundled sweep by name from
an empty folder, its files read with pyh5md), and every dependency at its lower bound."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("dem_core", "undulate_env", "agents")
#: import name -> distribution name, where they differ (pydantic_core: pydantic requires its
#: exact version, and pydantic's custom types are written against its core_schema)
DISTRIBUTION = {"yaml": "pyyaml", "stable_baselines3": "stable-baselines3", "PIL": "pillow",
                "distributed": "dask", "sb3_contrib": "sb3-contrib",
                "pydantic_core": "pydantic"}  # fmt: skip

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


#: Read every run file of a sweep folder with pyh5md (the fresh-venv tests run it there).
READ_WITH_PYH5MD = """
import sys
from pathlib import Path
import pyh5md
files = sorted(Path(sys.argv[1]).glob("*.h5"))
assert files, "no run files"
for path in files:
    with pyh5md.File(path, "r") as f:
        pos = pyh5md.element(f.particles_group("intruder"), "position")
        assert pos.value.attrs["unit"] == "m" and pos.time.attrs["unit"] == "s"
        assert pos.value.shape[1:] == (1, 2) and pos.step.shape[0] == pos.value.shape[0] > 1
        assert f["observables/metrics/mean_velocity"].attrs["unit"] == "m s-1"
        assert f["h5md/author"].attrs["name"] and f.attrs["reduced_domain"]
print("pyh5md read", len(files))
"""


def _venv(path: Path) -> str:
    """A fresh venv with the CPU torch, as the README installs it (an unpinned torch is CUDA)."""
    subprocess.run([sys.executable, "-m", "venv", str(path)], check=True, timeout=300)
    py = str(path / "bin" / "python")
    _pip(py, "torch==2.13.0")
    return py


def _pip(py: str, *args: str) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([py, "-m", "pip", "install", "--quiet", *args], capture_output=True,
                         text=True, timeout=1800)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return time.perf_counter() - t0


def lower_bounds(requirements: list[str]) -> list[str]:
    """``name==X`` for every ``name>=X`` (extras dropped), torch excepted: the only CPU build of
    torch at hand is the one the README installs (older ones on the registry are CUDA builds of
    several GB), so torch runs at that version and its lower bound is stable-baselines3's own."""
    pins = []
    for r in requirements:
        m = re.match(r"([A-Za-z0-9_.-]+)(\[[^\]]*\])?>=([^,; ]+)", r)
        assert m, f"requirement {r!r} has no lower bound"
        if m.group(1) != "torch":
            pins.append(f"{m.group(1)}=={m.group(3)}")
    return pins


def test_every_dependency_has_a_lower_bound() -> None:
    project = _project()
    pins = lower_bounds(project["dependencies"] + project["optional-dependencies"]["dev"])
    assert "gymnasium==1.1" in pins  # gymnasium.vector.AutoresetMode is absent from 1.0
    assert "stable-baselines3==2.6" in pins  # the first release that accepts gymnasium 1.1
    assert "sb3-contrib==2.6" in pins  # TQC and TimeFeatureWrapper, with stable-baselines3 2.6


@pytest.mark.slow  # minutes: a fresh venv, `pip install .`, the quick sweep by name
def test_fresh_install_runs_the_bundled_sweep_from_any_folder(tmp_path) -> None:
    """As a user would: `pip install .` (not editable) in a fresh venv, then from an empty
    folder `undulate sweep quick` and `undulate train smoke` by name; the run files read with
    pyh5md."""
    py = _venv(tmp_path / "venv")
    wall = {"install": _pip(py, str(ROOT), "pyh5md")}
    bin_dir = tmp_path / "venv" / "bin"
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "UNDULATE_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("PYTHONPATH", None)
    res = subprocess.run([py, "-c", "import dem_core; print(dem_core.__file__)"], cwd=work,
                         env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert "site-packages" in res.stdout, res.stdout + res.stderr  # not the checkout
    t0 = time.perf_counter()
    res = subprocess.run([str(bin_dir / "undulate"), "sweep", "quick", "--out", "q",
                          "--no-progress"], cwd=work, env=env, capture_output=True, text=True,
                         timeout=1800)  # fmt: skip
    wall["sweep quick"] = time.perf_counter() - t0
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    assert "16 run(s) computed" in res.stdout
    assert "compiling the DEM kernels" in res.stderr and "preparing packing" in res.stderr
    res = subprocess.run([py, "-c", READ_WITH_PYH5MD, str(work / "q")], cwd=work, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0 and "pyh5md read 16" in res.stdout, res.stderr[-3000:]
    t0 = time.perf_counter()
    res = subprocess.run([str(bin_dir / "undulate"), "train", "smoke", "--out", "t", "--quiet",
                          "--n-timesteps", "128"], cwd=work, env=env, capture_output=True,
                         text=True, timeout=1800)  # fmt: skip
    wall["train smoke"] = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr[-3000:]
    assert (work / "t" / "model.zip").is_file()
    res = subprocess.run([py, "-c", SMOKE], cwd=work, env=env, capture_output=True, text=True,
                         timeout=900)  # fmt: skip
    assert res.returncode == 0 and "env ok True" in res.stdout, res.stderr[-3000:]
    out = subprocess.run([str(bin_dir / "undulate"), "--version"], capture_output=True,
                         text=True, check=True).stdout  # fmt: skip
    assert out.startswith("undulate 0.")
    print("wall times (s):", {k: round(v, 1) for k, v in wall.items()})


@pytest.mark.slow  # minutes: a fresh venv with every dependency at its lower bound
def test_lowest_dependency_versions_pass_the_tests_that_use_them(tmp_path) -> None:
    """The declared lower bounds are true: install every dependency at exactly its bound (torch
    at the README's CPU build, see :func:`lower_bounds`), then run the fast tests of every part
    that imports them (numba kernels, gymnasium env, SB3 + sb3-contrib + torch + tensorboard
    training, h5py and pyh5md files, scipy packing checks, matplotlib figures, Dask, pydantic
    schemas, the CLI)."""
    py = _venv(tmp_path / "venv")
    project = _project()
    pins = lower_bounds(project["dependencies"] + project["optional-dependencies"]["dev"])
    constraints = tmp_path / "lower.txt"
    constraints.write_text("\n".join(pins) + "\n")
    wall = _pip(py, f"{ROOT}[dev]", "-c", str(constraints))
    freeze = subprocess.run([py, "-m", "pip", "list", "--format=freeze"], capture_output=True,
                            text=True, check=True).stdout  # fmt: skip

    def norm(name: str) -> str:  # PEP 503: stable_baselines3 is stable-baselines3
        return re.sub(r"[-_.]+", "-", name).lower()

    installed = {norm(n): v for n, v in (ln.split("==", 1) for ln in freeze.splitlines()
                                         if "==" in ln)}  # fmt: skip
    for pin in pins:
        name, version = pin.split("==")
        got = installed.get(norm(name), "")
        assert got == version or got.startswith(version + "."), f"{pin}: installed {got!r}"
    # the kernels compiled by this Numba go to their own cache, not the checkout's __pycache__
    env = {**os.environ, "UNDULATE_CACHE_DIR": str(tmp_path / "cache"),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # fmt: skip
    res = subprocess.run(
        [py, "-m", "pytest", "-q", "-x", "-m", "not slow", "-p", "no:cacheprovider",
         "tests/test_env.py", "tests/test_train.py", "tests/test_algorithms.py",
         "tests/test_h5md.py",
         "tests/test_presets.py", "tests/test_cache.py", "tests/test_cli.py",
         "tests/test_schema.py", "tests/test_validation_types.py",
         "tests/test_sweep.py::test_dask_local_cluster_runs_two_tiny_runs",
         # the committed JSON Schema files are rendered by the newest pydantic; 2.6 renders the
         # same schema in other words (a $ref wrapped in allOf, no additionalProperties: true, no
         # dataclass descriptions or propertyNames) with the same "required" lists and defaults
         "--deselect", "tests/test_schema.py::test_the_committed_schemas_are_current"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=2400,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    print(f"lower bounds installed in {wall:.0f} s:", " ".join(pins))


def test_slow_tests_exist_and_are_selected_by_the_marker() -> None:
    res = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", "slow",
                          "tests/test_packaging.py", "tests/test_kernel_ab.py"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stdout[-2000:]
    assert "test_fresh_install_runs_the_bundled_sweep_from_any_folder" in res.stdout
    assert "test_lowest_dependency_versions_pass_the_tests_that_use_them" in res.stdout
    assert "test_kernel_ab_times_each_variant" in res.stdout
