"""Simulation configuration: typed dataclasses, loaded and validated from YAML.

A configuration file (``configs/paper.yaml`` is the reference) describes *what* is simulated:
materials (paper Table I), contact coefficients (Table II), grain counts per packing fraction
(Table III), the box, the intruder, basal friction, the drive and the numerics. Everything is in
SI units. :func:`load_config` turns a YAML file (or a plain ``dict``) into a
:class:`SimulationConfig` and rejects unknown keys, wrong types and out-of-range values with a
:class:`ConfigError` that names the offending field (dotted path) and the accepted range.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .validation import parse_number


class ConfigError(ValueError):
    """Invalid configuration: the message names the field (dotted path) and the accepted range."""


#: The basal-friction rules (``basal_friction.rule``; docs/model.md, "Basal friction"):
#: ``coulomb`` holds a slow body only while its load is at most mu_s N (independent of dt);
#: ``stop`` is the paper's sentence as written (every body slower than v' is stopped, whatever its
#: load; the stop zeroes the half-step velocity, as a LIGGGHTS fix in ``post_force``);
#: ``stop_end_of_step`` zeroes the full-step velocity instead (a fix in ``end_of_step``);
#: ``coulomb_before_drive`` is ``coulomb`` with the hold tested before the external forces (the
#: drive) are added, as a LIGGGHTS basal fix ordered before ``fix addforce``: a held intruder then
#: creeps at F0 dt / m.
BASAL_RULES = ("coulomb", "stop", "stop_end_of_step", "coulomb_before_drive")


def preparation_rule(rule: str) -> str:
    """The rule a packing prepared under ``rule`` is, bit for bit, prepared under.

    A preparation applies no external force, and without one ``coulomb_before_drive`` is
    ``coulomb`` exactly; the packing cache shares their packings.
    """
    return "coulomb" if rule == "coulomb_before_drive" else rule


def check_basal_rule(value: Any, field: str = "basal_friction.rule") -> str:
    """``value`` if it names a basal rule, else a :class:`ConfigError` naming ``field``."""
    if not isinstance(value, str) or value not in BASAL_RULES:
        raise ConfigError(
            f"{field}: got {value!r}; must be one of {', '.join(repr(r) for r in BASAL_RULES)}"
        )
    return value


def basal_rule_index(value: Any, field: str = "basal_friction.rule") -> int:
    """The kernel's integer for a basal rule name (its index in :data:`BASAL_RULES`), validated."""
    return BASAL_RULES.index(check_basal_rule(value, field))


@dataclass(frozen=True)
class MaterialConfig:
    """Elastic solid (paper Table I)."""

    youngs_modulus: float  # Pa, > 0
    poisson_ratio: float  # in (-1, 0.5]
    density: float  # kg/m^3, > 0


@dataclass(frozen=True)
class ContactCoefficients:
    """Coefficients of one pair of body kinds (paper Table II)."""

    restitution: float  # in (0, 1]
    friction: float  # sliding (Coulomb) coefficient, >= 0


@dataclass(frozen=True)
class GrainSpecies:
    diameter: float  # m, > 0


@dataclass(frozen=True)
class GrainsConfig:
    material: str  # key into SimulationConfig.materials
    height: float  # m, > 0
    # e.g. {"small": GrainSpecies(0.004), "large": GrainSpecies(0.005)}
    species: dict[str, GrainSpecies]


@dataclass(frozen=True)
class IntruderConfig:
    material: str
    diameter: float  # m, > 0
    height: float  # m, > 0
    start: tuple[float, float]  # m, must lie inside the box (with its radius)
    target_x: float  # m, x_f; must lie inside the box and differ from start[0]


@dataclass(frozen=True)
class BoxConfig:
    """Rectangular box centred at the origin with four lateral walls."""

    length_x: float  # m, > 0
    length_y: float  # m, > 0
    wall_material: str


@dataclass(frozen=True)
class BasalCoefficients:
    static: float  # mu_s >= 0
    dynamic: float  # mu_d >= 0, and <= static


@dataclass(frozen=True)
class BasalFrictionConfig:
    grain: BasalCoefficients
    intruder: BasalCoefficients
    speed_threshold: float  # v' in m/s, > 0
    gravity: float  # m/s^2, >= 0
    spin_torque: bool = False  # optional basal Coulomb torque (2/3) mu_d N r; off in the paper
    rule: str = "coulomb"  # one of BASAL_RULES


@dataclass(frozen=True)
class DriveConfig:
    """The paper's forcing F = |F0 cos(omega t)| i + F0 sin(omega t) j (Eq. 3)."""

    F0: float  # N, >= 0
    omega: float  # rad/s, >= 0


@dataclass(frozen=True)
class PackingCount:
    """Grain counts for one packing fraction (paper Table III), keyed by species name."""

    counts: dict[str, int]


@dataclass(frozen=True)
class NumericsConfig:
    neighbor_skin: float = 5.0e-4  # m, Verlet skin, > 0
    # overlap guard: delta / min(r_i, r_j) above this raises; in (0, 1)
    max_overlap_ratio: float = 0.4


@dataclass(frozen=True)
class SimulationConfig:
    name: str
    materials: dict[str, MaterialConfig]
    intruder: IntruderConfig
    grains: GrainsConfig
    box: BoxConfig
    # keys: grain_grain, grain_intruder, grain_wall, intruder_wall
    contacts: dict[str, ContactCoefficients]
    basal_friction: BasalFrictionConfig
    drive: DriveConfig
    time_step: float  # s, > 0
    packings: dict[float, PackingCount]  # Table III: packing fraction -> counts
    packing_fraction: float  # the default packing fraction; a key of `packings`
    numerics: NumericsConfig = field(default_factory=NumericsConfig)


# --------------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------------

#: Directory holding the YAML presets (``configs/`` at the repository root).
CONFIGS_DIR: Path = Path(__file__).resolve().parent.parent / "configs"

#: The contact pairs a configuration must define, exactly.
CONTACT_KEYS: tuple[str, ...] = ("grain_grain", "grain_intruder", "grain_wall", "intruder_wall")

#: Densest packing of equal disks in the plane, pi / (2 sqrt 3) ~= 0.9069.
HEXAGONAL_CLOSE_PACKING: float = math.pi / (2.0 * math.sqrt(3.0))

#: Largest accepted |implied - key| between the packing fraction implied by the counts and its key.
PACKING_CONSISTENCY_TOLERANCE: float = 0.005

#: Tolerance when matching a packing fraction against the keys of ``packings``.
PACKING_KEY_TOLERANCE: float = 1e-9

_ROOT_REQUIRED = (
    "name",
    "materials",
    "intruder",
    "grains",
    "box",
    "contacts",
    "basal_friction",
    "drive",
    "time_step",
    "packings",
    "packing_fraction",
)
_ROOT_OPTIONAL = ("numerics",)


def _fail(path: str, value: Any, requirement: str) -> ConfigError:
    """Build the standard error: ``<path>: got <value>; <requirement>``."""
    return ConfigError(f"{path}: got {value!r}; {requirement}")


def _join(path: str, key: object) -> str:
    return f"{path}.{key}" if path else str(key)


def _mapping(value: Any, path: str) -> Mapping[Any, Any]:
    if not isinstance(value, Mapping):
        raise _fail(path or "<root>", value, "must be a mapping")
    return value


def _check_keys(
    value: Any, path: str, required: Sequence[str], optional: Sequence[str] = ()
) -> Mapping[Any, Any]:
    """Require a mapping holding all of ``required`` and nothing outside ``optional``."""
    mapping = _mapping(value, path)
    accepted = list(required) + list(optional)
    where = path or "<root>"
    unknown = [k for k in mapping if k not in accepted]
    if unknown:
        names = ", ".join(repr(k) for k in unknown)
        raise ConfigError(
            f"{_join(path, unknown[0])}: unknown key(s) {names} in {where}; "
            f"accepted keys: {', '.join(accepted)}"
        )
    missing = [k for k in required if k not in mapping]
    if missing:
        raise ConfigError(
            f"{_join(path, missing[0])}: missing required key(s) {', '.join(missing)} in {where}"
        )
    return mapping


def _float(
    value: Any,
    path: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Convert to a finite float (ints and numeric strings accepted) and check a range."""
    number, problem = parse_number(value, lo, hi, lo_open=lo_open, hi_open=hi_open)
    if problem is not None:
        raise _fail(path, value, problem)
    return number


def _positive(value: Any, path: str) -> float:
    return _float(value, path, lo=0.0, lo_open=True)


def _non_negative(value: Any, path: str) -> float:
    return _float(value, path, lo=0.0)


def _name(value: Any, path: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _fail(path, value, "must be a non-empty string")
    return value


def _count(value: Any, path: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _fail(path, value, "must be a non-negative integer")
    return int(value)


def _material(value: Any, path: str) -> MaterialConfig:
    m = _check_keys(value, path, ("youngs_modulus", "poisson_ratio", "density"))
    return MaterialConfig(
        youngs_modulus=_positive(m["youngs_modulus"], _join(path, "youngs_modulus")),
        poisson_ratio=_float(
            m["poisson_ratio"], _join(path, "poisson_ratio"), lo=-1.0, hi=0.5, lo_open=True
        ),
        density=_positive(m["density"], _join(path, "density")),
    )


def _materials(value: Any, path: str) -> dict[str, MaterialConfig]:
    m = _mapping(value, path)
    if not m:
        raise _fail(path, dict(m), "must define at least one material")
    out: dict[str, MaterialConfig] = {}
    for key, spec in m.items():
        name = _name(key, f"{path} key")
        out[name] = _material(spec, _join(path, name))
    return out


def _contacts(value: Any, path: str) -> dict[str, ContactCoefficients]:
    m = _check_keys(value, path, CONTACT_KEYS)
    out: dict[str, ContactCoefficients] = {}
    for key in CONTACT_KEYS:
        sub = _join(path, key)
        c = _check_keys(m[key], sub, ("restitution", "friction"))
        out[key] = ContactCoefficients(
            restitution=_float(
                c["restitution"], _join(sub, "restitution"), lo=0.0, hi=1.0, lo_open=True
            ),
            friction=_non_negative(c["friction"], _join(sub, "friction")),
        )
    return out


def _grains(value: Any, path: str) -> GrainsConfig:
    m = _check_keys(value, path, ("material", "height", "species"))
    sp_path = _join(path, "species")
    species_raw = _mapping(m["species"], sp_path)
    if not species_raw:
        raise _fail(sp_path, dict(species_raw), "must define at least one species")
    species: dict[str, GrainSpecies] = {}
    for key, spec in species_raw.items():
        name = _name(key, f"{sp_path} key")
        s = _check_keys(spec, _join(sp_path, name), ("diameter",))
        species[name] = GrainSpecies(
            diameter=_positive(s["diameter"], _join(sp_path, f"{name}.diameter"))
        )
    return GrainsConfig(
        material=_name(m["material"], _join(path, "material")),
        height=_positive(m["height"], _join(path, "height")),
        species=species,
    )


def _intruder(value: Any, path: str) -> IntruderConfig:
    m = _check_keys(value, path, ("material", "diameter", "height", "start", "target_x"))
    start_path = _join(path, "start")
    start = m["start"]
    if isinstance(start, (str, bytes)) or not isinstance(start, Sequence) or len(start) != 2:
        raise _fail(start_path, start, "must be a list of 2 numbers [x, y]")
    return IntruderConfig(
        material=_name(m["material"], _join(path, "material")),
        diameter=_positive(m["diameter"], _join(path, "diameter")),
        height=_positive(m["height"], _join(path, "height")),
        start=(_float(start[0], f"{start_path}[0]"), _float(start[1], f"{start_path}[1]")),
        target_x=_float(m["target_x"], _join(path, "target_x")),
    )


def _box(value: Any, path: str) -> BoxConfig:
    m = _check_keys(value, path, ("length_x", "length_y", "wall_material"))
    return BoxConfig(
        length_x=_positive(m["length_x"], _join(path, "length_x")),
        length_y=_positive(m["length_y"], _join(path, "length_y")),
        wall_material=_name(m["wall_material"], _join(path, "wall_material")),
    )


def _basal_coefficients(value: Any, path: str) -> BasalCoefficients:
    m = _check_keys(value, path, ("static", "dynamic"))
    static = _non_negative(m["static"], _join(path, "static"))
    dynamic = _non_negative(m["dynamic"], _join(path, "dynamic"))
    if dynamic > static:
        raise ConfigError(
            f"{path}.dynamic: got {m['dynamic']!r} > {path}.static = {m['static']!r}; "
            f"must satisfy dynamic <= static"
        )
    return BasalCoefficients(static=static, dynamic=dynamic)


def _basal_friction(value: Any, path: str) -> BasalFrictionConfig:
    m = _check_keys(
        value, path, ("grain", "intruder", "speed_threshold", "gravity"), ("spin_torque", "rule")
    )
    spin = m.get("spin_torque", False)
    if not isinstance(spin, bool):
        raise _fail(_join(path, "spin_torque"), spin, "must be a boolean (true or false)")
    rule = check_basal_rule(m.get("rule", "coulomb"), _join(path, "rule"))
    return BasalFrictionConfig(
        grain=_basal_coefficients(m["grain"], _join(path, "grain")),
        intruder=_basal_coefficients(m["intruder"], _join(path, "intruder")),
        speed_threshold=_positive(m["speed_threshold"], _join(path, "speed_threshold")),
        gravity=_non_negative(m["gravity"], _join(path, "gravity")),
        spin_torque=spin,
        rule=rule,
    )


def _drive(value: Any, path: str) -> DriveConfig:
    m = _check_keys(value, path, ("F0", "omega"))
    return DriveConfig(
        F0=_non_negative(m["F0"], _join(path, "F0")),
        omega=_non_negative(m["omega"], _join(path, "omega")),
    )


def _numerics(value: Any, path: str) -> NumericsConfig:
    m = _check_keys(value, path, (), ("neighbor_skin", "max_overlap_ratio"))
    default = NumericsConfig()
    return NumericsConfig(
        neighbor_skin=_positive(
            m.get("neighbor_skin", default.neighbor_skin), _join(path, "neighbor_skin")
        ),
        max_overlap_ratio=_float(
            m.get("max_overlap_ratio", default.max_overlap_ratio),
            _join(path, "max_overlap_ratio"),
            lo=0.0,
            hi=1.0,
            lo_open=True,
            hi_open=True,
        ),
    )


def _packings(value: Any, path: str, species: Sequence[str]) -> dict[float, PackingCount]:
    m = _mapping(value, path)
    if not m:
        raise _fail(path, dict(m), "must define at least one packing fraction")
    out: dict[float, PackingCount] = {}
    for key, counts_raw in m.items():
        key_path = _join(path, key)
        phi = _float(
            key, f"{key_path} (packing fraction key)", lo=0.0, hi=1.0, lo_open=True, hi_open=True
        )
        if any(abs(phi - other) <= PACKING_KEY_TOLERANCE for other in out):
            raise _fail(key_path, key, "duplicate packing fraction key")
        c = _check_keys(counts_raw, key_path, tuple(species))
        out[phi] = PackingCount(counts={s: _count(c[s], _join(key_path, s)) for s in species})
    return out


def _implied_fraction(
    counts: Mapping[str, int],
    species: Mapping[str, GrainSpecies],
    intruder_diameter: float,
    length_x: float,
    length_y: float,
) -> float:
    area = sum(n * math.pi * (species[s].diameter / 2.0) ** 2 for s, n in counts.items())
    area += math.pi * (intruder_diameter / 2.0) ** 2
    return area / (length_x * length_y)


def _find_packing_key(packings: Mapping[float, PackingCount], phi: float) -> float | None:
    for key in packings:
        if abs(key - phi) <= PACKING_KEY_TOLERANCE:
            return key
    return None


def implied_packing_fraction(cfg: SimulationConfig, phi_key: float) -> float:
    """Packing fraction implied by the counts of ``cfg.packings[phi_key]``.

    ``(sum_s N_s pi (d_s/2)^2 + pi (d_int/2)^2) / (Lx Ly)``: the intruder's area counts.
    ``phi_key`` is matched against the keys of ``cfg.packings`` with tolerance 1e-9.
    """
    key = _find_packing_key(cfg.packings, float(phi_key))
    if key is None:
        raise ConfigError(f"packings: got {phi_key!r}; must be one of {sorted(cfg.packings)}")
    return _implied_fraction(
        cfg.packings[key].counts,
        cfg.grains.species,
        cfg.intruder.diameter,
        cfg.box.length_x,
        cfg.box.length_y,
    )


def _validate(raw: Any) -> SimulationConfig:
    m = _check_keys(raw, "", _ROOT_REQUIRED, _ROOT_OPTIONAL)
    name = _name(m["name"], "name")
    materials = _materials(m["materials"], "materials")
    intruder = _intruder(m["intruder"], "intruder")
    grains = _grains(m["grains"], "grains")
    box = _box(m["box"], "box")
    contacts = _contacts(m["contacts"], "contacts")
    basal = _basal_friction(m["basal_friction"], "basal_friction")
    drive = _drive(m["drive"], "drive")
    time_step = _positive(m["time_step"], "time_step")
    numerics = _numerics(m.get("numerics", {}), "numerics")
    packings = _packings(m["packings"], "packings", list(grains.species))
    phi_default = _float(
        m["packing_fraction"], "packing_fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True
    )

    # Cross-field checks.
    for path, ref in (
        ("intruder.material", intruder.material),
        ("grains.material", grains.material),
        ("box.wall_material", box.wall_material),
    ):
        if ref not in materials:
            raise _fail(
                path, ref, f"must name a material defined in materials: {', '.join(materials)}"
            )

    r = intruder.diameter / 2.0
    half_x = box.length_x / 2.0 - r
    half_y = box.length_y / 2.0 - r
    x0, y0 = intruder.start
    if abs(x0) > half_x:
        raise _fail(
            "intruder.start[0]", x0, f"must satisfy |x| <= box.length_x/2 - radius = {half_x:g}"
        )
    if abs(y0) > half_y:
        raise _fail(
            "intruder.start[1]", y0, f"must satisfy |y| <= box.length_y/2 - radius = {half_y:g}"
        )
    if abs(intruder.target_x) > half_x:
        raise _fail(
            "intruder.target_x",
            intruder.target_x,
            f"must satisfy |target_x| <= box.length_x/2 - radius = {half_x:g}",
        )
    if intruder.target_x == x0:
        raise _fail(
            "intruder.target_x", intruder.target_x, f"must differ from intruder.start[0] = {x0:g}"
        )

    for phi, packing in packings.items():
        implied = _implied_fraction(
            packing.counts, grains.species, intruder.diameter, box.length_x, box.length_y
        )
        if implied > HEXAGONAL_CLOSE_PACKING:
            raise ConfigError(
                f"packings.{phi:g}: impossible packing fraction: counts imply {implied:.6f} "
                f"for key {phi:g}; must not exceed hexagonal close packing "
                f"{HEXAGONAL_CLOSE_PACKING:.4f}"
            )
        if abs(implied - phi) > PACKING_CONSISTENCY_TOLERANCE:
            raise ConfigError(
                f"packings.{phi:g}: impossible/inconsistent packing fraction: counts imply "
                f"{implied:.6f} but the key is {phi:g}; must be within "
                f"{PACKING_CONSISTENCY_TOLERANCE:g} of the key"
            )

    key = _find_packing_key(packings, phi_default)
    if key is None:
        raise _fail(
            "packing_fraction",
            m["packing_fraction"],
            f"must be one of the packings keys: {', '.join(f'{k:g}' for k in packings)}",
        )

    return SimulationConfig(
        name=name,
        materials=materials,
        intruder=intruder,
        grains=grains,
        box=box,
        contacts=contacts,
        basal_friction=basal,
        drive=drive,
        time_step=time_step,
        packings=packings,
        packing_fraction=key,
        numerics=numerics,
    )


def _same_key(a: object, b: object) -> bool:
    """Mapping keys match if equal, or if both are numbers/numeric strings with equal value."""
    if a == b:
        return True
    try:
        fa = float(a)  # type: ignore[arg-type]
        fb = float(b)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return math.isfinite(fa) and abs(fa - fb) <= PACKING_KEY_TOLERANCE


def _merge(base: Any, overrides: Mapping[Any, Any], path: str = "") -> dict[Any, Any]:
    """Recursively merge ``overrides`` into a copy of mapping ``base`` (overrides win)."""
    out: dict[Any, Any] = dict(base) if isinstance(base, Mapping) else {}
    for key, value in overrides.items():
        target = next((k for k in out if _same_key(k, key)), key)
        if isinstance(value, Mapping) and isinstance(out.get(target), Mapping):
            out[target] = _merge(out[target], value, _join(path, key))
        else:
            out[target] = copy.deepcopy(value)
    return out


def preset_path(name: str) -> Path:
    """Path of the preset ``configs/<name>.yaml``; ConfigError listing the presets if absent."""
    path = CONFIGS_DIR / f"{name}.yaml"
    if not path.is_file():
        available = (
            sorted(p.stem for p in CONFIGS_DIR.glob("*.yaml")) if CONFIGS_DIR.is_dir() else []
        )
        raise ConfigError(
            f"preset: got {name!r}; no file {path}; available presets: "
            f"{', '.join(available) or '(none)'}"
        )
    return path


def _is_preset_name(source: str) -> bool:
    return (
        "/" not in source
        and os.sep not in source
        and (os.altsep is None or os.altsep not in source)
        and not source.endswith((".yaml", ".yml"))
    )


def _read_source(source: str | os.PathLike[str] | Mapping[str, Any]) -> Any:
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source))
    if isinstance(source, str) and _is_preset_name(source):
        path = preset_path(source)
    elif isinstance(source, (str, os.PathLike)):
        path = Path(source)
    else:
        raise ConfigError(f"source: got {source!r}; must be a preset name, a YAML path or a dict")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"source: got {str(path)!r}; cannot read file: {exc}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"source: got {str(path)!r}; invalid YAML: {exc}") from exc


def load_config(
    source: str | os.PathLike[str] | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
) -> SimulationConfig:
    """Load and validate a configuration.

    ``source`` is a preset name (``"paper"``, ``"small"``: no path separator, no ``.yaml``), a
    path to a YAML file, or a plain mapping. ``overrides`` is a nested mapping merged into the raw
    mapping before validation, e.g. ``{"time_step": 1e-6, "basal_friction": {"gravity": 0.0}}``;
    its keys are validated like the file's. Any problem raises :class:`ConfigError` naming the
    dotted field path, the offending value and the accepted range or type; that includes a
    ``time_step`` too long to resolve the contacts (:func:`dem_core.timestep.check_time_step`).
    """
    raw = _read_source(source)
    raw = _mapping(raw, "")
    if overrides is not None:
        if not isinstance(overrides, Mapping):
            raise _fail("overrides", overrides, "must be a mapping")
        raw = _merge(raw, overrides)
    cfg = _validate(raw)
    # dt against the contact and Rayleigh times (dem_core.timestep; imported here: it imports us)
    from .timestep import check_time_step

    check_time_step(cfg)
    return cfg


def config_to_dict(cfg: SimulationConfig) -> dict[str, Any]:
    """Plain-Python (YAML-serialisable) form of ``cfg``; ``load_config`` of it returns ``cfg``."""
    return {
        "name": cfg.name,
        "materials": {
            name: {
                "youngs_modulus": m.youngs_modulus,
                "poisson_ratio": m.poisson_ratio,
                "density": m.density,
            }
            for name, m in cfg.materials.items()
        },
        "intruder": {
            "material": cfg.intruder.material,
            "diameter": cfg.intruder.diameter,
            "height": cfg.intruder.height,
            "start": [float(cfg.intruder.start[0]), float(cfg.intruder.start[1])],
            "target_x": cfg.intruder.target_x,
        },
        "grains": {
            "material": cfg.grains.material,
            "height": cfg.grains.height,
            "species": {s: {"diameter": g.diameter} for s, g in cfg.grains.species.items()},
        },
        "box": {
            "length_x": cfg.box.length_x,
            "length_y": cfg.box.length_y,
            "wall_material": cfg.box.wall_material,
        },
        "contacts": {
            k: {"restitution": c.restitution, "friction": c.friction}
            for k, c in cfg.contacts.items()
        },
        "basal_friction": {
            "grain": {
                "static": cfg.basal_friction.grain.static,
                "dynamic": cfg.basal_friction.grain.dynamic,
            },
            "intruder": {
                "static": cfg.basal_friction.intruder.static,
                "dynamic": cfg.basal_friction.intruder.dynamic,
            },
            "speed_threshold": cfg.basal_friction.speed_threshold,
            "gravity": cfg.basal_friction.gravity,
            "spin_torque": cfg.basal_friction.spin_torque,
            "rule": cfg.basal_friction.rule,
        },
        "drive": {"F0": cfg.drive.F0, "omega": cfg.drive.omega},
        "time_step": cfg.time_step,
        "packings": {phi: dict(p.counts) for phi, p in cfg.packings.items()},
        "packing_fraction": cfg.packing_fraction,
        "numerics": {
            "neighbor_skin": cfg.numerics.neighbor_skin,
            "max_overlap_ratio": cfg.numerics.max_overlap_ratio,
        },
    }
