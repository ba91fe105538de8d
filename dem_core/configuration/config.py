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
import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import yaml

from ..physics.basal import BASAL_RULES
from ..support.errors import ConfigError
from ..support.schema import (
    STRICT,
    Choice,
    Deferred,
    ExactKeys,
    Flag,
    Inline,
    Integer,
    Name,
    NonEmpty,
    Number,
    Pair,
    shown,
    validate,
)
from .presets import PresetError, bundled_root, resolve
from .timestep import TIME_STEP, check_time_step


def preparation_rule(rule: str) -> str:
    """The rule a packing prepared under ``rule`` is, bit for bit, prepared under.

    A preparation applies no external force, and without one ``coulomb_before_drive`` is
    ``coulomb`` exactly; the packing cache shares their packings.
    """
    return "coulomb" if rule == "coulomb_before_drive" else rule


#: The contact pairs a configuration must define, exactly.
CONTACT_KEYS: tuple[str, ...] = ("grain_grain", "grain_intruder", "grain_wall", "intruder_wall")

# The field types below are the schema (dem_core.support.schema): load_config validates a YAML
# mapping against these dataclasses directly, so a field's range is declared once, beside the field.
# Every constraint a field type carries is the schema's own (a range, a non-empty table, a pair,
# exact keys): a validation calls no code of this module back; what relates several fields is
# checked here, in plain code, after the schema has returned (_validate). The time step is the one
# field the schema declares without checking it: its range's upper bound is the contact times, so
# its one check, the type and the lower bound first, is check_time_step's (load_config).
Positive = Number(0.0, lo_open=True)
NonNegative = Number(0.0)
Finite = Number()
Fraction = Number(0.0, 1.0, lo_open=True, hi_open=True)
Count = Integer(0)
PoissonRatio = Number(-1.0, 0.5, lo_open=True)
Restitution = Number(0.0, 1.0, lo_open=True)
Rule = Choice(BASAL_RULES)
OptionalRule = Choice(BASAL_RULES, optional=True)
Point = Pair(Finite, "numbers [x, y]")
#: The time step: declared, checked by check_time_step alone (see above)
TimeStep = Deferred(TIME_STEP)


@dataclass(frozen=True)
class MaterialConfig:
    """Elastic solid (paper Table I)."""

    __pydantic_config__ = STRICT
    youngs_modulus: Positive  # Pa
    poisson_ratio: PoissonRatio
    density: Positive  # kg/m^3


@dataclass(frozen=True)
class ContactCoefficients:
    """Coefficients of one pair of body kinds (paper Table II)."""

    __pydantic_config__ = STRICT
    restitution: Restitution
    friction: NonNegative  # sliding (Coulomb) coefficient


@dataclass(frozen=True)
class GrainSpecies:
    __pydantic_config__ = STRICT
    diameter: Positive  # m


@dataclass(frozen=True)
class GrainsConfig:
    __pydantic_config__ = STRICT
    material: Name  # key into SimulationConfig.materials
    height: Positive  # m
    # e.g. {"small": GrainSpecies(0.004), "large": GrainSpecies(0.005)}
    species: Annotated[dict[Name, GrainSpecies], NonEmpty("species")]


@dataclass(frozen=True)
class IntruderConfig:
    __pydantic_config__ = STRICT
    material: Name
    diameter: Positive  # m
    height: Positive  # m
    start: Point  # m, inside the box
    target_x: Finite  # m, x_f; must lie inside the box and differ from start[0]


@dataclass(frozen=True)
class BoxConfig:
    """Rectangular box centred at the origin with four lateral walls."""

    __pydantic_config__ = STRICT
    length_x: Positive  # m
    length_y: Positive  # m
    wall_material: Name


@dataclass(frozen=True)
class BasalCoefficients:
    __pydantic_config__ = STRICT
    static: NonNegative  # mu_s
    dynamic: NonNegative  # mu_d, <= static


@dataclass(frozen=True)
class BasalFrictionConfig:
    __pydantic_config__ = STRICT
    grain: BasalCoefficients
    intruder: BasalCoefficients
    speed_threshold: Positive  # v' in m/s
    gravity: NonNegative  # m/s^2
    spin_torque: Flag = False  # optional basal Coulomb torque (2/3) mu_d N r; off in the paper
    rule: Rule = "coulomb"  # one of BASAL_RULES
    #: the intruder's own rule (None: ``rule``, one rule for every body). The paper's sentence
    #: can then act on the grains while the intruder, for which its Table II gives a dynamic
    #: coefficient only, keeps a Coulomb contact with the plate.
    intruder_rule: OptionalRule = None


@dataclass(frozen=True)
class DriveConfig:
    """The paper's forcing F = |F0 cos(omega t)| i + F0 sin(omega t) j (Eq. 3)."""

    __pydantic_config__ = STRICT
    F0: NonNegative  # N
    omega: NonNegative  # rad/s


@dataclass(frozen=True)
class PackingCount:
    """Grain counts for one packing fraction (paper Table III), keyed by species name.

    In a file it is the mapping of counts itself (``0.807: {small: 5131, large: 3284}``): the
    schema reads it so (:class:`~dem_core.support.schema.Inline`).
    """

    counts: dict[Name, Count]


@dataclass(frozen=True)
class NumericsConfig:
    __pydantic_config__ = STRICT
    neighbor_skin: Positive = 5.0e-4  # m, Verlet skin
    # overlap guard: delta / min(r_i, r_j) above this raises
    max_overlap_ratio: Fraction = 0.4


#: The four contact pairs, each exactly once.
Contacts = ExactKeys(ContactCoefficients, CONTACT_KEYS, "contacts")


@dataclass(frozen=True)
class SimulationConfig:
    __pydantic_config__ = STRICT
    name: Name
    materials: Annotated[dict[Name, MaterialConfig], NonEmpty("material")]
    intruder: IntruderConfig
    grains: GrainsConfig
    box: BoxConfig
    # keys: grain_grain, grain_intruder, grain_wall, intruder_wall
    contacts: Contacts
    basal_friction: BasalFrictionConfig
    drive: DriveConfig
    time_step: TimeStep  # s; checked by check_time_step (load_config), not by the schema
    # Table III: packing fraction -> counts
    packings: Annotated[
        dict[Fraction, Annotated[PackingCount, Inline("counts")]], NonEmpty("packing fraction")
    ]
    packing_fraction: Fraction  # the default packing fraction; a key of `packings`
    numerics: NumericsConfig = field(default_factory=NumericsConfig)


# --------------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------------

#: Directory holding the YAML presets: the installed ``undulate_configs`` package (the
#: repository's ``configs/``), see :mod:`dem_core.configuration.presets`.
CONFIGS_DIR: Path = bundled_root()

#: Densest packing of equal disks in the plane, pi / (2 sqrt 3) ~= 0.9069.
HEXAGONAL_CLOSE_PACKING: float = math.pi / (2.0 * math.sqrt(3.0))

#: Largest accepted |implied - key| between the packing fraction implied by the counts and its key.
PACKING_CONSISTENCY_TOLERANCE: float = 0.005

#: Tolerance when matching a packing fraction against the keys of ``packings``.
PACKING_KEY_TOLERANCE: float = 1e-9

def _fail(path: str, value: Any, requirement: str) -> ConfigError:
    """Build the standard error: ``<path>: got <value>; <requirement>``."""
    return ConfigError(f"{path}: got {shown(value)}; {requirement}")


def _mapping(value: Any, path: str) -> Mapping[Any, Any]:
    if not isinstance(value, Mapping):
        raise _fail(path or "<root>", value, "must be a mapping")
    return value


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


_RAISE: Any = object()


def match_packing_fraction(
    packings: Mapping[float, Any], packing_fraction: float, *, missing: Any = _RAISE
) -> Any:
    """The key of ``packings`` within :data:`PACKING_KEY_TOLERANCE` of ``packing_fraction``.

    The one place a packing fraction is matched against a packings table (Table III). Without a
    match: ``missing`` if given, else a :class:`ConfigError` naming ``packing_fraction`` and
    the keys.
    """
    for key in packings:
        if abs(key - float(packing_fraction)) <= PACKING_KEY_TOLERANCE:
            return key
    if missing is not _RAISE:
        return missing
    raise ConfigError(
        f"packing_fraction: got {packing_fraction!r}; must be one of "
        f"{sorted(packings)} (the config's packings table)"
    )


def _validate(raw: Any) -> SimulationConfig:
    cfg: SimulationConfig = validate(SimulationConfig, _mapping(raw, ""), ConfigError)
    # Cross-field checks (what the field types cannot say alone).
    materials, intruder, grains, box = cfg.materials, cfg.intruder, cfg.grains, cfg.box
    for path, coefficients in (
        ("basal_friction.grain", cfg.basal_friction.grain),
        ("basal_friction.intruder", cfg.basal_friction.intruder),
    ):
        if coefficients.dynamic > coefficients.static:
            raise ConfigError(
                f"{path}.dynamic: got {coefficients.dynamic!r} > {path}.static = "
                f"{coefficients.static!r}; must satisfy dynamic <= static"
            )
    species = list(grains.species)
    seen: list[float] = []
    for phi, packing in cfg.packings.items():
        path = f"packings.{phi:g}"
        if any(abs(phi - other) <= PACKING_KEY_TOLERANCE for other in seen):
            raise _fail(path, phi, "duplicate packing fraction key")
        seen.append(phi)
        unknown = [s for s in packing.counts if s not in species]
        if unknown:
            raise ConfigError(
                f"{path}.{unknown[0]}: unknown key {unknown[0]!r} in {path}; accepted keys "
                f"(the grains.species): {', '.join(species)}"
            )
        missing = [s for s in species if s not in packing.counts]
        if missing:
            raise ConfigError(f"{path}.{missing[0]}: missing required key(s) {', '.join(missing)}")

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
    if intruder.target_x <= x0:  # the drive's x component |F0 cos wt| never pulls back
        raise _fail(
            "intruder.target_x",
            intruder.target_x,
            f"must be > intruder.start[0] = {x0:g} (the drive pushes towards +x only; a target "
            "behind the start is never reached)",
        )

    for phi, packing in cfg.packings.items():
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

    key = match_packing_fraction(cfg.packings, cfg.packing_fraction, missing=None)
    if key is None:
        raise _fail(
            "packing_fraction",
            cfg.packing_fraction,
            f"must be one of the packings keys: {', '.join(f'{k:g}' for k in cfg.packings)}",
        )
    return dataclasses.replace(cfg, packing_fraction=key)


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
            out[target] = _merge(out[target], value, f"{path}.{key}" if path else str(key))
        else:
            out[target] = copy.deepcopy(value)
    return out


def preset_path(name: str) -> Path:
    """Path of the bundled preset ``name``; ConfigError listing the presets if absent."""
    try:
        return resolve(name, "preset")
    except PresetError as exc:
        raise ConfigError(str(exc)) from None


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
    ``time_step`` too long to resolve the contacts
    (:func:`dem_core.configuration.timestep.check_time_step`).
    """
    raw = _read_source(source)
    raw = _mapping(raw, "")
    if overrides is not None:
        if not isinstance(overrides, Mapping):
            raise _fail("overrides", overrides, "must be a mapping")
        raw = _merge(raw, overrides)
    cfg = _validate(raw)
    # dt's one check: a number > 0, then against the contact and Rayleigh times (timestep)
    dt = check_time_step(cfg)
    return cfg if dt is cfg.time_step else dataclasses.replace(cfg, time_step=dt)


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
            # only when set: a config with one rule for every body keeps its dict (and hashes)
            **({"intruder_rule": cfg.basal_friction.intruder_rule}
               if cfg.basal_friction.intruder_rule is not None else {}),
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
