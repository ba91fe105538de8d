"""Is a configuration's time step small enough to resolve its contacts?

Two time scales bound the DEM step (both from the config alone, before any body exists):

* the Rayleigh time of each body kind, T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766), with
  G = E / (2 (1 + nu)) and R the smallest radius of that kind: the time a Rayleigh wave needs to
  cross the body. The paper keeps dt below 10% of it (the usual DEM rule).
* the duration of a light contact of each pair type (grain-grain, grain-intruder, grain-wall,
  intruder-wall), t_c = pi sqrt(m* / k_n), with Herman's secant stiffness at vanishing overlap
  k_n = pi E_c h_m f(0) and the reduced mass m* (a wall's partner keeps its own mass): half a
  period of the undamped contact spring. Below about ten steps per contact the semi-implicit
  Euler step no longer resolves a collision, and near 2/pi of t_c per step it is unstable.

:func:`check_time_step` (called by :func:`dem_core.load_config`) is a time step's one check: it
raises :class:`ConfigError` when dt is not a finite number > 0 (:data:`TIME_STEP`, in the
schema's words) or is well above either bound (more than :data:`ERROR_RAYLEIGH_FRACTION` of T_R,
or fewer than :data:`MIN_STEPS_PER_CONTACT` steps per contact), and warns when dt is above the
paper's 10% of T_R but still resolves the contacts. The paper's dt = 3.2 us is 3.7% of the steel
intruder's Rayleigh time (86 us) and 2% of the stiffest (intruder-wall) contact time (0.15 ms).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..physics.contact import effective_modulus, normal_stiffness
from ..support.errors import ConfigError
from ..support.schema import Number, validate
from .disks import disk_mass

if TYPE_CHECKING:  # a config is read, not built: no import of configuration.config at run time
    from .config import SimulationConfig

#: The paper's rule: dt below this fraction of the Rayleigh time (a warning above it).
RAYLEIGH_FRACTION = 0.1
#: dt above this fraction of the shortest Rayleigh time is an error.
ERROR_RAYLEIGH_FRACTION = 0.3
#: Fewer steps than this per (shortest) contact is an error.
MIN_STEPS_PER_CONTACT = 10.0
#: A time step's type and lower bound: a finite number > 0, s (its upper bound is physics, the
#: contact and Rayleigh times). A configuration's ``time_step`` field declares it
#: (:func:`~dem_core.support.schema.Deferred`) and :func:`check_time_step` checks it.
TIME_STEP = Number(0.0, lo_open=True)


class TimeStepWarning(UserWarning):
    """dt above the paper's 10% of the Rayleigh time, but still resolving the contacts."""


@dataclass(frozen=True)
class TimeScales:
    """The time scales that bound dt, each with the body kind or pair it comes from."""

    rayleigh_time: float  # s, shortest over the body kinds
    rayleigh_body: str
    contact_time: float  # s, shortest over the pair types
    contact_pair: str


def rayleigh_time(radius: float, density: float, youngs_modulus: float, poisson: float) -> float:
    """T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766), s."""
    shear = youngs_modulus / (2.0 * (1.0 + poisson))
    return math.pi * radius * math.sqrt(density / shear) / (0.1631 * poisson + 0.8766)


def time_scales(cfg: SimulationConfig) -> TimeScales:
    """The shortest Rayleigh time and the shortest light-contact duration of a config."""
    mats = cfg.materials
    grain = mats[cfg.grains.material]
    intr = mats[cfg.intruder.material]
    wall = mats[cfg.box.wall_material]
    r_grain = 0.5 * min(s.diameter for s in cfg.grains.species.values())
    r_int = 0.5 * cfg.intruder.diameter
    h_g, h_i = cfg.grains.height, cfg.intruder.height
    m_grain = disk_mass(grain.density, r_grain, h_g)
    m_int = disk_mass(intr.density, r_int, h_i)
    rayleigh = {
        f"grain ({cfg.grains.material}, d = {2e3 * r_grain:g} mm)": rayleigh_time(
            r_grain, grain.density, grain.youngs_modulus, grain.poisson_ratio
        ),
        f"intruder ({cfg.intruder.material}, d = {2e3 * r_int:g} mm)": rayleigh_time(
            r_int, intr.density, intr.youngs_modulus, intr.poisson_ratio
        ),
    }

    def e_c(a, b) -> float:
        return effective_modulus(
            a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio
        )

    pairs = {  # name: (E_c, h_m, m*)
        "grain-grain": (e_c(grain, grain), h_g, 0.5 * m_grain),
        "grain-intruder": (e_c(grain, intr), min(h_g, h_i), m_grain * m_int / (m_grain + m_int)),
        "grain-wall": (e_c(grain, wall), h_g, m_grain),
        "intruder-wall": (e_c(intr, wall), h_i, m_int),
    }
    # a light contact's duration pi sqrt(m* / k0), k0 the kernel's Herman stiffness at zero
    # overlap (where the contact radius drops out), evaluated in Python: a config loads without
    # compiling anything
    k0 = getattr(normal_stiffness, "py_func", normal_stiffness)
    contact = {
        name: math.pi * math.sqrt(m / k0(0.0, 1.0, h, E)) for name, (E, h, m) in pairs.items()
    }
    body = min(rayleigh, key=rayleigh.get)
    pair = min(contact, key=contact.get)
    return TimeScales(rayleigh[body], body, contact[pair], pair)


def check_time_step(cfg: SimulationConfig, name: str = "time_step") -> float:
    """``cfg.time_step`` as a float, checked once: a finite number > 0 (:data:`TIME_STEP`, the
    message the schema would give) that resolves the contacts, else :class:`ConfigError`; a
    warning (:class:`TimeStepWarning`) if it is above the paper's 10% of the Rayleigh time.
    ``name``: the key the messages name (``packing_time_step`` for the dt a packing is prepared
    at)."""
    dt = validate(TIME_STEP, cfg.time_step, ConfigError, name)  # the range first
    ts = time_scales(cfg)
    limit = min(ERROR_RAYLEIGH_FRACTION * ts.rayleigh_time, ts.contact_time / MIN_STEPS_PER_CONTACT)
    if dt > limit:
        raise ConfigError(
            f"{name}: got {dt:g} s; must be <= {limit:.3g} s (at most "
            f"{ERROR_RAYLEIGH_FRACTION:g} of the Rayleigh time {ts.rayleigh_time:.3g} s of the "
            f"{ts.rayleigh_body} and at least {MIN_STEPS_PER_CONTACT:g} steps per contact of "
            f"{ts.contact_time:.3g} s, {ts.contact_pair}); the paper keeps it below "
            f"{RAYLEIGH_FRACTION:g} of the Rayleigh time, "
            f"{RAYLEIGH_FRACTION * ts.rayleigh_time:.3g} s"
        )
    if dt > RAYLEIGH_FRACTION * ts.rayleigh_time:
        warnings.warn(
            f"{name} = {dt:g} s is {dt / ts.rayleigh_time:.0%} of the Rayleigh time "
            f"{ts.rayleigh_time:.3g} s of the {ts.rayleigh_body}; the paper keeps it below "
            f"{RAYLEIGH_FRACTION:.0%} ({RAYLEIGH_FRACTION * ts.rayleigh_time:.3g} s)",
            TimeStepWarning,
            stacklevel=3,
        )
    return dt


def system_contact_time(system: Any) -> tuple[float, str]:
    """The shortest light-contact duration of a built system's body kinds (s) and its pair.

    The same t_c = pi sqrt(m* / k0) as :func:`time_scales`, from the system's own tables: each
    kind's smallest body, every pair of the kinds present and each kind against the walls (if
    any). A system carries no Rayleigh time (its materials are folded into the tables).
    """
    import numpy as np

    b, c = system.bodies, system.contacts
    names = tuple(system.kind_names)
    smallest = {}
    for kind in np.unique(b.kind):
        of_kind = np.flatnonzero(b.kind == kind)
        i = int(of_kind[np.argmin(b.radius[of_kind])])
        smallest[int(kind)] = (float(b.mass[i]), float(b.height[i]))
    k0 = getattr(normal_stiffness, "py_func", normal_stiffness)

    def name(k: int) -> str:
        return names[k] if k < len(names) else f"kind {k}"

    times = {}
    kinds = sorted(smallest)
    for n, a in enumerate(kinds):
        ma, ha = smallest[a]
        for bk in kinds[n:]:
            mb, hb = smallest[bk]
            m = ma * mb / (ma + mb)
            times[f"{name(a)}-{name(bk)}"] = math.pi * math.sqrt(
                m / k0(0.0, 1.0, min(ha, hb), float(c.pair_Ec[a, bk])))
        if system.box is not None:
            times[f"{name(a)}-wall"] = math.pi * math.sqrt(
                ma / k0(0.0, 1.0, ha, float(c.wall_Ec[a])))
    pair = min(times, key=times.get)
    return times[pair], pair


def check_system_time_step(system: Any, dt: Any, name: str = "dt") -> float:
    """``dt`` as a float if it is finite, > 0 and resolves the contacts of ``system`` (at
    least :data:`MIN_STEPS_PER_CONTACT` steps per contact, the bound :func:`check_time_step`
    holds a configuration to); else a ``ValueError`` naming ``name`` and the accepted range."""
    contact, pair = system_contact_time(system)
    limit = contact / MIN_STEPS_PER_CONTACT
    value = float(dt) if isinstance(dt, (int, float)) and not isinstance(dt, bool) else None
    if value is None or not (math.isfinite(value) and 0.0 < value <= limit):
        raise ValueError(
            f"{name}: got {dt!r}; must be a finite time step in (0, {limit:.3g}] s (at least "
            f"{MIN_STEPS_PER_CONTACT:g} steps per contact of {contact:.3g} s, {pair})"
        )
    return value


__all__ = [
    "ERROR_RAYLEIGH_FRACTION",
    "MIN_STEPS_PER_CONTACT",
    "RAYLEIGH_FRACTION",
    "TIME_STEP",
    "TimeScales",
    "TimeStepWarning",
    "check_system_time_step",
    "check_time_step",
    "rayleigh_time",
    "system_contact_time",
    "time_scales",
]
