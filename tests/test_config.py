"""Tests for configuration loading and validation (dem_core.configuration.config)."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from dem_core.configuration.config import (
    ConfigError,
    SimulationConfig,
    config_to_dict,
    load_config,
    preset_path,
)

TABLE_III = {
    0.76: (4832, 3092),
    0.79: (5023, 3215),
    0.80: (5087, 3256),
    0.805: (5118, 3276),
    0.806: (5125, 3280),
    0.807: (5131, 3284),
    0.81: (5150, 3296),
}


@pytest.fixture(scope="module")
def paper_raw() -> dict[str, Any]:
    with open(preset_path("paper"), encoding="utf-8") as fh:
        return yaml.safe_load(fh)


@pytest.fixture
def raw(paper_raw: dict[str, Any]) -> dict[str, Any]:
    return copy.deepcopy(paper_raw)


def _raises(raw: dict[str, Any], *fragments: str, overrides: dict | None = None) -> str:
    """Assert load_config(raw) raises ConfigError whose message contains every fragment."""
    with pytest.raises(ConfigError, match=re.escape(fragments[0])) as info:
        load_config(raw, overrides)
    message = str(info.value)
    for fragment in fragments[1:]:
        assert fragment in message, (fragment, message)
    return message


# ------------------------------------------------------------------ presets


def test_paper_preset_has_table_values() -> None:
    cfg = load_config("paper")
    assert isinstance(cfg, SimulationConfig)
    assert cfg.name == "paper"
    steel, pu, glass = (cfg.materials[k] for k in ("steel", "polyurethane", "glass"))
    assert (steel.youngs_modulus, steel.poisson_ratio, steel.density) == (1.96e9, 0.29, 7800.0)
    assert (pu.youngs_modulus, pu.poisson_ratio, pu.density) == (4.14e6, 0.5, 1280.0)
    assert (glass.youngs_modulus, glass.poisson_ratio, glass.density) == (0.64e11, 0.23, 2500.0)
    assert cfg.intruder.material == "steel"
    assert (cfg.intruder.diameter, cfg.intruder.height) == (0.016, 0.0036)
    assert cfg.intruder.start == (-0.16, 0.0) and cfg.intruder.target_x == 0.16
    assert cfg.grains.material == "polyurethane" and cfg.grains.height == 0.0032
    assert cfg.grains.species["small"].diameter == 0.004
    assert cfg.grains.species["large"].diameter == 0.005
    assert (cfg.box.length_x, cfg.box.length_y, cfg.box.wall_material) == (0.4, 0.4, "glass")
    c = cfg.contacts
    assert (c["grain_grain"].restitution, c["grain_grain"].friction) == (0.3, 1.2)
    assert (c["grain_intruder"].restitution, c["grain_intruder"].friction) == (0.7, 1.8)
    assert (c["grain_wall"].restitution, c["grain_wall"].friction) == (0.7, 0.4)
    assert (c["intruder_wall"].restitution, c["intruder_wall"].friction) == (0.7, 0.4)
    b = cfg.basal_friction
    assert (b.grain.static, b.grain.dynamic) == (0.7, 0.4)
    assert (b.intruder.static, b.intruder.dynamic) == (0.7, 0.7)
    assert (b.speed_threshold, b.gravity, b.spin_torque) == (5.0e-4, 9.81, False)
    assert (cfg.drive.F0, cfg.drive.omega) == (0.8, 100.0)
    assert cfg.time_step == 3.2e-6 and isinstance(cfg.time_step, float)
    assert cfg.packing_fraction == 0.807
    assert set(cfg.packings) == set(TABLE_III)
    for phi, (n_small, n_large) in TABLE_III.items():
        assert cfg.packings[phi].counts == {"small": n_small, "large": n_large}
    assert abs(implied_packing_fraction(cfg, 0.807) - 0.807) < 1e-3
    assert (cfg.numerics.neighbor_skin, cfg.numerics.max_overlap_ratio) == (5.0e-4, 0.4)


def implied_packing_fraction(cfg, phi: float) -> float:
    """The packing fraction the counts of ``cfg.packings[phi]`` imply, the intruder's disk
    included: (sum_s N_s pi (d_s/2)^2 + pi (d_int/2)^2) / (Lx Ly)."""
    counts = cfg.packings[phi].counts
    species = cfg.grains.species
    disks = sum(n * math.pi * (species[s].diameter / 2.0) ** 2 for s, n in counts.items())
    disks += math.pi * (cfg.intruder.diameter / 2.0) ** 2
    return disks / (cfg.box.length_x * cfg.box.length_y)


def test_small_preset_loads() -> None:
    cfg = load_config("small")
    assert cfg.name == "small"
    assert (cfg.box.length_x, cfg.box.length_y) == (0.12, 0.08)
    assert cfg.intruder.start == (-0.04, 0.0) and cfg.intruder.target_x == 0.04
    assert cfg.packing_fraction == 0.80  # measured default, see configs/small.yaml
    paper = load_config("paper")
    assert cfg.materials == paper.materials and cfg.contacts == paper.contacts
    assert cfg.basal_friction == paper.basal_friction and cfg.drive == paper.drive
    assert cfg.time_step == paper.time_step and cfg.grains == paper.grains
    for phi, packing in cfg.packings.items():
        assert abs(implied_packing_fraction(cfg, phi) - phi) < 1e-3
        ratio = packing.counts["large"] / packing.counts["small"]
        assert abs(ratio - 3284 / 5131) < 0.01


def test_load_from_path_and_preset_errors(tmp_path: Path) -> None:
    assert load_config(preset_path("paper")) == load_config(str(preset_path("paper")))
    with pytest.raises(ConfigError, match="available presets: .*paper"):
        preset_path("no_such_preset")
    with pytest.raises(ConfigError, match="cannot read file"):
        load_config(tmp_path / "missing.yaml")


def test_round_trip(tmp_path: Path) -> None:
    for name in ("paper", "small"):
        cfg = load_config(name)
        assert load_config(config_to_dict(cfg)) == cfg
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(config_to_dict(cfg)), encoding="utf-8")
        assert load_config(path) == cfg


def test_overrides(raw: dict[str, Any]) -> None:
    cfg = load_config(raw, {"time_step": 1e-6, "basal_friction": {"gravity": 0.0}})
    assert cfg.time_step == 1e-6 and cfg.basal_friction.gravity == 0.0
    assert cfg.basal_friction.grain.static == 0.7  # untouched siblings survive the merge
    cfg = load_config(raw, {"packings": {"0.807": {"small": 5130}}})
    assert cfg.packings[0.807].counts == {"small": 5130, "large": 3284}
    _raises(
        raw, "basal_friction.gravty", "accepted keys", overrides={"basal_friction": {"gravty": 1}}
    )
    _raises(raw, "bogus", "unknown key", overrides={"bogus": 1})


def test_numeric_strings_and_ints_accepted(raw: dict[str, Any]) -> None:
    raw["time_step"] = "3.2e-6"
    raw["materials"]["steel"]["youngs_modulus"] = "1.96e9"  # PyYAML gives this form as str
    raw["materials"]["steel"]["density"] = 7800
    raw["packings"] = {str(k): v for k, v in raw["packings"].items()}
    raw["packing_fraction"] = "0.807"
    cfg = load_config(raw)
    assert cfg.time_step == 3.2e-6 and cfg.materials["steel"].youngs_modulus == 1.96e9
    assert cfg.materials["steel"].density == 7800.0 and 0.807 in cfg.packings
    del raw["numerics"]
    assert load_config(raw).numerics.neighbor_skin == 5.0e-4  # defaults


# ------------------------------------------------------------------ errors


def test_unknown_key_top_level(raw: dict[str, Any]) -> None:
    raw["colour"] = "red"
    _raises(raw, "colour", "unknown key", "accepted keys", "time_step")


def test_unknown_key_nested(raw: dict[str, Any]) -> None:
    raw["contacts"]["grain_grain"]["stiffness"] = 1.0
    _raises(raw, "contacts.grain_grain.stiffness", "accepted keys: restitution, friction")
    raw["contacts"]["grain_grain"].pop("stiffness")
    raw["contacts"]["grain_floor"] = {"restitution": 0.5, "friction": 0.5}
    _raises(raw, "contacts.grain_floor", "unknown key")


def test_missing_key(raw: dict[str, Any]) -> None:
    del raw["drive"]["omega"]
    _raises(raw, "drive.omega", "missing required key")
    del raw["time_step"]
    _raises(raw, "time_step", "missing required key")


def test_missing_contact_pair(raw: dict[str, Any]) -> None:
    del raw["contacts"]["intruder_wall"]
    _raises(raw, "contacts.intruder_wall", "missing required key")


def test_wrong_types(raw: dict[str, Any]) -> None:
    bad = copy.deepcopy(raw)
    bad["drive"]["F0"] = "strong"
    _raises(bad, "drive.F0", "'strong'", "expected a number", "must be >= 0")
    bad = copy.deepcopy(raw)
    bad["box"]["length_x"] = True
    _raises(bad, "box.length_x", "expected a number")
    bad = copy.deepcopy(raw)
    bad["intruder"]["start"] = [-0.16, 0.0, 0.0]
    _raises(bad, "intruder.start", "must be a list of 2 numbers")
    bad = copy.deepcopy(raw)
    bad["packings"][0.807]["small"] = 5131.5
    _raises(bad, "packings.0.807.small", "must be a non-negative integer")
    bad = copy.deepcopy(raw)
    bad["basal_friction"]["spin_torque"] = "no"
    _raises(bad, "basal_friction.spin_torque", "must be a boolean")
    bad = copy.deepcopy(raw)
    bad["name"] = ""
    _raises(bad, "name", "must be a non-empty string")
    bad = copy.deepcopy(raw)
    bad["contacts"] = [1, 2]
    _raises(bad, "contacts", "must be a mapping")


@pytest.mark.parametrize("value", [0, 0.0, 1.5, -0.2])
def test_restitution_out_of_range(raw: dict[str, Any], value: float) -> None:
    raw["contacts"]["grain_grain"]["restitution"] = value
    _raises(raw, "contacts.grain_grain.restitution", repr(value), "must be in (0, 1]")


def test_other_ranges(raw: dict[str, Any]) -> None:
    cases = [
        (("materials", "glass", "poisson_ratio"), 0.6, "must be in (-1, 0.5]"),
        (("materials", "steel", "youngs_modulus"), 0.0, "must be > 0"),
        (("materials", "steel", "density"), -1.0, "must be > 0"),
        (("contacts", "grain_wall", "friction"), -0.1, "must be >= 0"),
        (("basal_friction", "speed_threshold"), 0.0, "must be > 0"),
        (("basal_friction", "gravity"), -9.81, "must be >= 0"),
        (("drive", "omega"), -1.0, "must be >= 0"),
        (("numerics", "max_overlap_ratio"), 1.0, "must be in (0, 1)"),
        (("numerics", "neighbor_skin"), 0.0, "must be > 0"),
        (("grains", "height"), 0.0, "must be > 0"),
        (("box", "length_y"), float("inf"), "must be finite"),
    ]
    for keys, value, text in cases:
        bad = copy.deepcopy(raw)
        node = bad
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value
        _raises(bad, ".".join(keys), text)


def test_negative_diameter(raw: dict[str, Any]) -> None:
    bad = copy.deepcopy(raw)
    bad["grains"]["species"]["small"]["diameter"] = -0.004
    _raises(bad, "grains.species.small.diameter", "-0.004", "must be > 0")
    raw["intruder"]["diameter"] = -0.016
    _raises(raw, "intruder.diameter", "must be > 0")


@pytest.mark.parametrize("value", [0.0, -3.2e-6, float("nan")])
def test_bad_time_step(raw: dict[str, Any], value: float) -> None:
    raw["time_step"] = value
    text = "must be finite" if math.isnan(value) else "must be > 0"
    _raises(raw, "time_step", text, "must be > 0")


def test_dynamic_above_static(raw: dict[str, Any]) -> None:
    raw["basal_friction"]["grain"]["dynamic"] = 0.8
    _raises(raw, "basal_friction.grain.dynamic", "basal_friction.grain.static", "dynamic <= static")


def test_intruder_outside_box(raw: dict[str, Any]) -> None:
    bad = copy.deepcopy(raw)
    bad["intruder"]["start"] = [-0.195, 0.0]  # |x| > 0.2 - 0.008
    _raises(bad, "intruder.start[0]", "box.length_x/2 - radius = 0.192")
    bad = copy.deepcopy(raw)
    bad["intruder"]["start"] = [0.0, 0.25]
    _raises(bad, "intruder.start[1]", "box.length_y/2 - radius")
    bad = copy.deepcopy(raw)
    bad["intruder"]["target_x"] = 0.3
    _raises(bad, "intruder.target_x", "box.length_x/2 - radius")
    bad = copy.deepcopy(raw)
    bad["intruder"]["target_x"] = -0.16
    _raises(bad, "intruder.target_x", "must be > intruder.start[0]")
    bad["intruder"]["target_x"] = -0.17  # behind the start: the drive never gets there
    _raises(bad, "intruder.target_x", "must be > intruder.start[0] = -0.16 (the drive pushes")


def test_unknown_material_reference(raw: dict[str, Any]) -> None:
    for section, key in (
        ("intruder", "material"),
        ("grains", "material"),
        ("box", "wall_material"),
    ):
        bad = copy.deepcopy(raw)
        bad[section][key] = "unobtainium"
        _raises(bad, f"{section}.{key}", "'unobtainium'", "must name a material defined")


def test_impossible_packing_fraction(raw: dict[str, Any]) -> None:
    bad = copy.deepcopy(raw)
    bad["packings"][0.807] = {"small": 4832, "large": 3092}  # implies ~0.760
    msg = _raises(bad, "packings.0.807", "impossible/inconsistent packing fraction", "0.760")
    assert "within 0.005" in msg
    bad = copy.deepcopy(raw)
    bad["packings"][0.95] = {"small": 6100, "large": 3900}  # above hexagonal close packing
    _raises(bad, "packings.0.95", "hexagonal close packing 0.9069")
    bad = copy.deepcopy(raw)
    bad["packings"][1.2] = {"small": 1, "large": 1}
    _raises(bad, "packings.1.2", "must be in (0, 1)")
    bad = copy.deepcopy(raw)
    bad["packings"][0.807] = {"small": 5131}
    _raises(bad, "packings.0.807.large", "missing required key")
    bad = copy.deepcopy(raw)
    bad["packings"][0.807]["medium"] = 3
    _raises(bad, "packings.0.807.medium", "unknown key")


def test_packing_fraction_not_in_table(raw: dict[str, Any]) -> None:
    raw["packing_fraction"] = 0.808
    _raises(raw, "packing_fraction", "0.808", "must be one of the packings keys", "0.807")




# ------------------------------------------------------------------ checks the schema's types carry


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        (("materials",), "materials: got {}; must define at least one material"),
        (("grains", "species"), "grains.species: got {}; must define at least one species"),
        (("packings",), "packings: got {}; must define at least one packing fraction"),
    ],
)
def test_empty_tables_are_refused(raw: dict[str, Any], keys: tuple[str, ...], message: str) -> None:
    node = raw
    for key in keys[:-1]:
        node = node[key]
    node[keys[-1]] = {}
    assert _raises(raw, message) == message


def test_the_start_pair(raw: dict[str, Any]) -> None:
    for bad in ([-0.16], "ab", {"x": 0.0, "y": 0.0}, None):
        raw["intruder"]["start"] = bad
        _raises(raw, f"intruder.start: got {bad!r}; must be a list of 2 numbers [x, y]")
    raw["intruder"]["start"] = [-0.16, "x"]
    _raises(raw, "intruder.start[1]: got 'x'; expected a number")
    raw["intruder"]["start"] = [-0.16, 0]
    assert load_config(raw).intruder.start == (-0.16, 0.0)


def test_contact_keys_are_exact(raw: dict[str, Any]) -> None:
    raw["contacts"]["grain_floor"] = 3  # the key is named before its value is looked at
    _raises(raw, "contacts.grain_floor: unknown key 'grain_floor' in contacts; accepted keys: "
                 "grain_grain, grain_intruder, grain_wall, intruder_wall")  # fmt: skip
    del raw["contacts"]["grain_floor"]
    del raw["contacts"]["grain_grain"]
    _raises(raw, "contacts.grain_grain: missing required key")


def test_grain_counts_are_read_as_the_mapping_itself(raw: dict[str, Any]) -> None:
    cfg = load_config(raw)
    assert type(cfg.packings[0.807]).__name__ == "PackingCount"
    assert cfg.packings[0.807].counts == {"small": 5131, "large": 3284}
    raw["packings"][0.807] = 5
    _raises(raw, "packings.0.807: got 5; must be a mapping")
    raw["packings"][0.807] = {"small": -1, "large": 3284}
    _raises(raw, "packings.0.807.small: got -1; must be a non-negative integer")


def test_a_validation_calls_no_code_of_the_config_module_back() -> None:
    """Every field type's check is the schema's: validating a preset enters
    dem_core.configuration.config only through load_config and its own plain-code helpers,
    never from below (a call from dem_core.support.schema into it)."""
    import sys

    calls: list[str] = []

    def profile(frame: Any, event: str, arg: Any) -> None:
        if event == "call" and frame.f_globals.get("__name__") == "dem_core.configuration.config":
            caller = frame.f_back
            while caller is not None and not caller.f_globals.get("__name__", "").startswith(
                "dem_core"
            ):
                caller = caller.f_back  # pydantic's frames in between
            if caller is not None and caller.f_globals["__name__"] == "dem_core.support.schema":
                calls.append(frame.f_code.co_name)

    sys.setprofile(profile)
    try:
        load_config("small", {"packing_fraction": 0.79, "basal_friction": {"rule": "stop"}})
    finally:
        sys.setprofile(None)
    assert calls == []
