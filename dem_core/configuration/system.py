"""Static description of a system: bodies (structure of arrays), contact tables, box, numerics.

Bodies carry a ``kind`` index (the paper has two: 0 = grain, 1 = intruder). Contact coefficients are
tables indexed by kind: ``pair_*[k_i, k_j]`` for disk-disk contacts and ``wall_*[k]`` for a disk
against the lateral walls. Building these from a
:class:`~dem_core.configuration.config.SimulationConfig` is done by :func:`system_from_config`;
tests and users can also assemble any system by hand.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import InitVar, dataclass, field, replace
from typing import Any

import numpy as np

from ..physics.basal import basal_rule_index
from ..physics.contact import damping_beta, effective_modulus, effective_shear_modulus
from .config import SimulationConfig
from .disks import disk_mass

GRAIN = 0
INTRUDER = 1
KIND_NAMES = ("grain", "intruder")


@dataclass(frozen=True)
class Material:
    youngs_modulus: float
    poisson_ratio: float
    density: float


@dataclass
class Bodies:
    """Per-body constants (float64 / int64 arrays of length n)."""

    radius: np.ndarray
    height: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    kind: np.ndarray
    basal_static: np.ndarray
    basal_dynamic: np.ndarray
    fixed: np.ndarray  # uint8: 1 = immovable (infinite mass), for tests and fixtures

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    @classmethod
    def disks(
        cls,
        radius,
        height,
        density,
        kind,
        basal_static,
        basal_dynamic,
        fixed=None,
    ) -> Bodies:
        """Disks of uniform density: m = rho pi r^2 h, I = m r^2 / 2 about z."""
        radius = np.ascontiguousarray(radius, dtype=np.float64)
        n = radius.shape[0]

        def full(value, dtype=np.float64):
            out = np.empty(n, dtype=dtype)
            out[:] = value
            return out

        height = full(height)
        density = full(density)
        if np.any(radius <= 0) or np.any(height <= 0) or np.any(density <= 0):
            raise ValueError("bodies: radius, height and density must be > 0")
        mass = disk_mass(density, radius, height)
        return cls(
            radius=radius,
            height=height,
            mass=mass,
            inertia=0.5 * mass * radius**2,
            kind=full(kind, np.int64),
            basal_static=full(basal_static),
            basal_dynamic=full(basal_dynamic),
            fixed=full(0 if fixed is None else fixed, np.uint8),
        )


@dataclass
class ContactTable:
    """Per-kind contact constants: E_c, G_c/E_c, damping beta and Coulomb mu."""

    pair_Ec: np.ndarray
    pair_g: np.ndarray
    pair_beta: np.ndarray
    pair_mu: np.ndarray
    wall_Ec: np.ndarray
    wall_g: np.ndarray
    wall_beta: np.ndarray
    wall_mu: np.ndarray

    @classmethod
    def build(
        cls,
        kind_materials: list[Material],
        pair_coefficients: dict[tuple[int, int], tuple[float, float]],
        wall_material: Material | None = None,
        wall_coefficients: dict[int, tuple[float, float]] | None = None,
    ) -> ContactTable:
        """Tables from each kind's material and (restitution, friction) per kind pair / wall."""
        k = len(kind_materials)
        t = {name: np.zeros((k, k)) for name in ("Ec", "g", "beta", "mu")}
        w = {name: np.zeros(k) for name in ("Ec", "g", "beta", "mu")}
        for a in range(k):
            for b in range(k):
                key = (a, b) if (a, b) in pair_coefficients else (b, a)
                e, mu = pair_coefficients[key]
                ma, mb = kind_materials[a], kind_materials[b]
                args = (ma.youngs_modulus, ma.poisson_ratio, mb.youngs_modulus, mb.poisson_ratio)
                t["Ec"][a, b] = effective_modulus(*args)
                t["g"][a, b] = effective_shear_modulus(*args) / t["Ec"][a, b]
                t["beta"][a, b] = damping_beta(e)
                t["mu"][a, b] = mu
            if wall_material is not None and wall_coefficients is not None:
                e, mu = wall_coefficients[a]
                ma = kind_materials[a]
                args = (
                    ma.youngs_modulus,
                    ma.poisson_ratio,
                    wall_material.youngs_modulus,
                    wall_material.poisson_ratio,
                )
                w["Ec"][a] = effective_modulus(*args)
                w["g"][a] = effective_shear_modulus(*args) / w["Ec"][a]
                w["beta"][a] = damping_beta(e)
                w["mu"][a] = mu
        return cls(
            pair_Ec=t["Ec"], pair_g=t["g"], pair_beta=t["beta"], pair_mu=t["mu"],
            wall_Ec=w["Ec"], wall_g=w["g"], wall_beta=w["beta"], wall_mu=w["mu"],
        )  # fmt: skip


#: The fields a System's rule names come from, as its errors name them.
RULE_FIELDS = ("system.basal_rule", "system.intruder_basal_rule")


@dataclass
class System:
    """Everything that does not change during a run.

    The kernel reads the basal rules as indices (their place in ``BASAL_RULES``): the System
    resolves its rule names into :attr:`rule_indices` once, when it is built (a name that is no
    rule is refused then), and the kernel's parameters are built from those. A simulation
    changes a rule or the time step by building a new System (``Simulation.set_basal_rule``,
    ``set_time_step``). A rule written into a built System by hand (``system.basal_rule = ...``)
    is resolved, and checked, when the indices are next read.

    ``checked_rules`` (not a field): rule names the builder has already checked, with their
    kernel indices (:attr:`~dem_core.configuration.scenario.Scenario.rule_indices` for a System
    read from a scenario's packing, :meth:`checked_rule_indices` for a copy of a System). A rule
    name of the System that is one of them (the same string) takes its index; any other name is
    resolved and checked, so a System read from a file without them, or from a file whose names
    differ, is checked in full.
    """

    bodies: Bodies
    contacts: ContactTable
    dt: float
    box: tuple[float, float, float, float] | None = None  # (x_lo, x_hi, y_lo, y_hi); None: no walls
    gravity: float = 9.81
    speed_threshold: float = 5.0e-4
    spin_torque: bool = False
    basal_rule: str = "coulomb"  # a name in physics.basal.BASAL_RULES
    #: the rule of the intruder kind's bodies (None: ``basal_rule``, one rule for every body)
    intruder_basal_rule: str | None = None
    max_overlap_ratio: float = 0.4
    skin: float = 5.0e-4
    intruder: int = -1  # index of the driven body, -1 if none
    target_x: float | None = None
    kind_names: tuple[str, ...] = KIND_NAMES
    metadata: dict = field(default_factory=dict)
    #: What the errors of a bad rule name (a setter names its own arguments); not a field.
    rule_fields: InitVar[tuple[str, str]] = RULE_FIELDS
    #: Rule names already checked, with their indices (see the class docstring); not a field.
    checked_rules: InitVar[Mapping[str, int] | None] = None

    def __post_init__(
        self, rule_fields: tuple[str, str], checked_rules: Mapping[str, int] | None
    ) -> None:
        self._resolve_rules(rule_fields, checked_rules)

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        if name in ("basal_rule", "intruder_basal_rule"):
            # the indices no longer say the names: resolved again when next read
            object.__setattr__(self, "_rule_indices", None)

    def _resolve_rules(
        self, fields: tuple[str, str] = RULE_FIELDS, checked: Mapping[str, int] | None = None
    ) -> tuple[int, int]:
        def index(name: Any, where: str) -> int:
            if checked and type(name) is str and name in checked:
                return checked[name]  # a name checked already: its index, not matched again
            return basal_rule_index(name, where)

        rule = index(self.basal_rule, fields[0])
        intruder = (rule if self.intruder_basal_rule is None
                    else index(self.intruder_basal_rule, fields[1]))  # fmt: skip
        self._rule_indices = (rule, intruder)
        return rule, intruder

    def checked_rule_indices(self) -> dict[str, int]:
        """This System's rule names with their indices, as resolved (and checked) when it was
        built: the ``checked_rules`` of a copy, which then does not match them again. Empty after
        a rule was written by hand and not yet resolved (a copy then checks its names)."""
        if self._rule_indices is None:
            return {}
        rule, intruder = self._rule_indices
        names = {self.basal_rule: rule}
        if self.intruder_basal_rule is not None:
            names[self.intruder_basal_rule] = intruder
        return names

    @property
    def rule_indices(self) -> tuple[int, int]:
        """The kernel's indices of (:attr:`basal_rule`, :attr:`basal_rule_of_intruder`), resolved
        when the System was built; after a rule was written into it, resolved (and checked) here:
        a ConfigError naming ``system.basal_rule`` or ``system.intruder_basal_rule`` if it is
        not a rule."""
        indices = self._rule_indices
        return self._resolve_rules() if indices is None else indices

    @property
    def basal_rule_index(self) -> int:
        """The kernel's index of :attr:`basal_rule`."""
        return self.rule_indices[0]

    @property
    def intruder_basal_rule_index(self) -> int:
        """The kernel's index of the intruder kind's rule (:attr:`basal_rule_of_intruder`)."""
        return self.rule_indices[1]

    @property
    def n(self) -> int:
        return self.bodies.n

    @property
    def basal_rule_of_intruder(self) -> str:
        """The basal rule the intruder kind's bodies run under."""
        return self.basal_rule if self.intruder_basal_rule is None else self.intruder_basal_rule

    def with_(self, **changes) -> System:
        """A copy with ``changes``; its rule names, where they are this System's, are not
        matched again (a changed rule is resolved and checked)."""
        return replace(self, checked_rules=self.checked_rule_indices(), **changes)


def kind_materials(cfg: SimulationConfig) -> list[Material]:
    """[grain material, intruder material] from the config."""
    return [
        Material(**vars(cfg.materials[cfg.grains.material])),
        Material(**vars(cfg.materials[cfg.intruder.material])),
    ]


def contact_table_from_config(cfg: SimulationConfig) -> ContactTable:
    """The paper's Table II mapped onto (grain, intruder) kinds and the glass walls."""
    c = cfg.contacts
    pair = {
        (GRAIN, GRAIN): (c["grain_grain"].restitution, c["grain_grain"].friction),
        (GRAIN, INTRUDER): (c["grain_intruder"].restitution, c["grain_intruder"].friction),
        # A second intruder is not in the paper; reuse the grain-intruder values.
        (INTRUDER, INTRUDER): (c["grain_intruder"].restitution, c["grain_intruder"].friction),
    }
    wall = {
        GRAIN: (c["grain_wall"].restitution, c["grain_wall"].friction),
        INTRUDER: (c["intruder_wall"].restitution, c["intruder_wall"].friction),
    }
    return ContactTable.build(
        kind_materials(cfg), pair, Material(**vars(cfg.materials[cfg.box.wall_material])), wall
    )


def system_from_config(
    cfg: SimulationConfig,
    radius: np.ndarray,
    kind: np.ndarray,
    *,
    walls: bool = True,
    intruder: int | None = None,
    fixed: np.ndarray | None = None,
) -> System:
    """A system of disks with the config's materials and coefficients.

    ``radius`` and ``kind`` (GRAIN / INTRUDER) give the bodies; heights, densities and basal
    coefficients follow from the kind. ``intruder`` defaults to the first INTRUDER body.
    """
    kind = np.asarray(kind, dtype=np.int64)
    mats = kind_materials(cfg)
    is_int = kind == INTRUDER
    bf = cfg.basal_friction
    bodies = Bodies.disks(
        radius=radius,
        height=np.where(is_int, cfg.intruder.height, cfg.grains.height),
        density=np.where(is_int, mats[INTRUDER].density, mats[GRAIN].density),
        kind=kind,
        basal_static=np.where(is_int, bf.intruder.static, bf.grain.static),
        basal_dynamic=np.where(is_int, bf.intruder.dynamic, bf.grain.dynamic),
        fixed=fixed,
    )
    if intruder is None:
        hits = np.flatnonzero(is_int)
        intruder = int(hits[0]) if hits.size else -1
    half_x, half_y = 0.5 * cfg.box.length_x, 0.5 * cfg.box.length_y
    return System(
        bodies=bodies,
        contacts=contact_table_from_config(cfg),
        dt=cfg.time_step,
        box=(-half_x, half_x, -half_y, half_y) if walls else None,
        gravity=bf.gravity,
        speed_threshold=bf.speed_threshold,
        spin_torque=bf.spin_torque,
        basal_rule=bf.rule,
        intruder_basal_rule=bf.intruder_rule,
        max_overlap_ratio=cfg.numerics.max_overlap_ratio,
        skin=cfg.numerics.neighbor_skin,
        intruder=intruder,
        target_x=cfg.intruder.target_x,
        metadata={"config": cfg.name},
    )
