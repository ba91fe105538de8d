"""Bundled configurations by name: presets, sweeps and training configs found from any folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.cli import main
from agents.sweeps.sweep import SweepError, load_sweep
from dem_core import load_config
from dem_core.configuration.config import ConfigError
from dem_core.configuration.presets import PACKAGE, PresetError, bundled_root, names, resolve

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parent.parent


def test_every_kind_is_found_by_name_from_another_folder(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # nothing here: the names must come from the package
    assert {"paper", "small"} <= set(names("preset"))
    assert {"quick", "paper", "basal/long", "repro/paper_high"} <= set(names("sweep"))
    assert {"smoke", "study_frequency"} <= set(names("train"))
    assert load_config("paper").name == load_config(ROOT / "configs" / "paper.yaml").name
    assert load_sweep("quick").name == "quick"
    assert load_sweep("basal/long") == load_sweep(ROOT / "configs/sweeps/basal/long.yaml")
    assert resolve("study-frequency", "train") == resolve("study_frequency", "train")
    assert resolve("smoke", "train").read_text() == (ROOT / "configs/ppo/smoke.yaml").read_text()


def test_a_local_path_still_wins_for_sweeps(tmp_path, monkeypatch) -> None:
    text = (ROOT / "configs/sweeps/quick.yaml").read_text().replace("name: quick", "name: mine")
    (tmp_path / "mine.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert resolve("mine.yaml", "sweep") == Path("mine.yaml")
    assert load_sweep("mine.yaml").name == "mine"
    (tmp_path / "quick").write_text(text)  # a local file named like a bundled sweep
    assert resolve("quick", "sweep") == Path("quick")


def test_unknown_names_list_what_exists(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SweepError, match=r"sweep: got 'quik'; not a bundled name.*quick"):
        load_sweep("quik")
    with pytest.raises(SweepError, match=r"got 'configs/sweeps/quick.yaml'; no such file"):
        load_sweep("configs/sweeps/quick.yaml")
    with pytest.raises(ConfigError, match="available presets: paper, small"):
        load_config("papr")
    with pytest.raises(PresetError, match="kind: got 'model'"):
        names("model")
    assert main(["train", "no_such_config", "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "training config: got 'no_such_config'" in err
    assert "study_frequency" in err


def test_presets_command_lists_the_bundled_names(capsys) -> None:
    assert main(["presets"]) == 0
    out = capsys.readouterr().out
    assert str(bundled_root()) in out and "quick" in out and "study_frequency" in out


def test_every_configs_folder_ships_under_a_non_generic_name() -> None:
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = set(tool["packages"])
    assert tool["package-dir"] == {PACKAGE: "configs"}
    assert "configs" not in packages and not any(p.startswith("configs.") for p in packages)
    folders = {p.parent for p in (ROOT / "configs").rglob("*.yaml")}
    for folder in folders:
        rel = folder.relative_to(ROOT / "configs").parts
        assert ".".join((PACKAGE, *rel)) in packages, f"configs/{'/'.join(rel)} would not ship"
