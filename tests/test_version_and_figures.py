"""One version source (pyproject.toml) and one way to make figures (matplotlib's Figure API)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import dem_core

ROOT = Path(__file__).resolve().parent.parent


def test_the_version_comes_from_pyproject_only() -> None:
    text = (ROOT / "pyproject.toml").read_text()
    project = re.search(r"^\[project\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S).group(1)
    version = re.search(r'^version\s*=\s*"([^"]+)"', project, re.M).group(1)
    assert dem_core.__version__ == version
    assert dem_core.code_version().startswith(version)
    # no second literal in the package
    source = (ROOT / "dem_core" / "support" / "version.py").read_text()
    assert not re.search(r'__version__\s*=\s*["\']', source)


def test_figures_are_made_without_pyplot(tmp_path) -> None:
    out = tmp_path / "f.png"
    code = (
        "import sys\n"
        "from agents.common.figures import colormap, subplots\n"
        "fig, axes = subplots(1, 2, figsize=(4, 2))\n"
        "axes[0].plot([0, 1], [0, 1], color=colormap('viridis')(0.5))\n"
        f"fig.savefig({str(out)!r}, dpi=50)\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'\n"
    )
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert out.stat().st_size > 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_module_switches_the_backend_or_uses_pyplot() -> None:
    for path in sorted((ROOT / "agents").rglob("*.py")):
        text = path.read_text()
        found = re.search(r"^\s*matplotlib\.use\(|import matplotlib\.pyplot", text, re.M)
        assert not found, path.relative_to(ROOT)
