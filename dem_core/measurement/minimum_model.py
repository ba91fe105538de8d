"""The paper's minimum model of the optimal frequency (docs/model.md §12, paper Sec. IV E).

The packing is taken as ``N_fc`` force chains in parallel between the intruder and the walls, each
a series of ``L_fc / d_g`` grain-grain contacts of Herman stiffness ``k_contact``:

    k_contact = pi E_c h_m f(delta r_c / (2 h_m^2))         (Herman's disk law, grain-grain)
    k_eff     = N_fc k_contact d_g / L_fc,   N_fc = 2,  L_fc = 50 d_g
    omega_0   = sqrt(k_eff / m_int)

With the paper's polyurethane grains (E_c from E = 4.14 MPa, nu = 0.5, h_m = 3.2 mm), the steel
intruder (m_int = rho pi r^2 h = 5.65 g) and a vanishing overlap, omega_0 = 143.8 rad/s; at the
overlap of a typically loaded contact (53.7 um, k_contact ~ 3180 N/m) it is 150.1 rad/s, the
paper's "about 150 rad/s" (its conclusions' 24.5 Hz is 154 rad/s). ``d_g`` cancels in k_eff; it
enters only through r_c when the overlap is not zero (two grains of the mean diameter:
r_c = d_g / 4).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from ..configuration.config import SimulationConfig, load_config
from ..configuration.disks import disk_mass
from ..physics.contact import effective_modulus, normal_stiffness


@dataclass(frozen=True)
class MinimumModel:
    """omega_0 and the quantities it is built from (SI units)."""

    omega_0: float  # rad/s
    frequency_hz: float  # omega_0 / (2 pi)
    k_contact: float  # N/m, one grain-grain contact
    k_eff: float  # N/m
    m_int: float  # kg
    E_c: float  # Pa, grain-grain contact modulus
    h_m: float  # m
    r_c: float  # m
    d_g: float  # m, mean grain diameter
    overlap: float  # m
    n_chains: int
    chain_length_grains: float  # L_fc / d_g

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def herman_contact_stiffness(E_c: float, h_m: float, r_c: float, overlap: float = 0.0) -> float:
    """Herman's secant stiffness pi E_c h_m f(overlap r_c / (2 h_m^2)), N/m."""
    if overlap < 0:
        raise ValueError(f"overlap = {overlap!r}: must be >= 0")
    return float(normal_stiffness(overlap, r_c, h_m, E_c))  # the kernel's contact law


def natural_frequency(
    config: Any = "paper",
    overlap: float = 0.0,
    *,
    n_chains: int = 2,
    chain_length_grains: float = 50.0,
    mean_diameter: float | None = None,
) -> MinimumModel:
    """The minimum model for a config (preset name, path or :class:`SimulationConfig`).

    ``overlap`` is the grain-grain overlap delta_n (m) at which k_contact is evaluated (default 0:
    the small-overlap limit). ``mean_diameter`` defaults to the mean of the species diameters
    (4.5 mm for the paper's grains).
    """
    cfg = config if isinstance(config, SimulationConfig) else load_config(config)
    grain = cfg.materials[cfg.grains.material]
    E_c = effective_modulus(
        grain.youngs_modulus, grain.poisson_ratio, grain.youngs_modulus, grain.poisson_ratio
    )
    h_m = cfg.grains.height
    d_g = mean_diameter
    if d_g is None:
        ds = [s.diameter for s in cfg.grains.species.values()]
        d_g = sum(ds) / len(ds)
    r_c = d_g / 4.0  # two grains of radius d_g / 2
    k_contact = herman_contact_stiffness(E_c, h_m, r_c, overlap)
    k_eff = n_chains * k_contact * d_g / (chain_length_grains * d_g)
    intr = cfg.intruder
    rho = cfg.materials[intr.material].density
    m_int = disk_mass(rho, 0.5 * intr.diameter, intr.height)
    omega_0 = math.sqrt(k_eff / m_int)
    return MinimumModel(
        omega_0=omega_0,
        frequency_hz=omega_0 / (2.0 * math.pi),
        k_contact=k_contact,
        k_eff=k_eff,
        m_int=m_int,
        E_c=E_c,
        h_m=h_m,
        r_c=r_c,
        d_g=d_g,
        overlap=float(overlap),
        n_chains=int(n_chains),
        chain_length_grains=float(chain_length_grains),
    )


def omega_0(config: Any = "paper", overlap: float = 0.0) -> float:
    """The natural frequency omega_0 = sqrt(k_eff / m_int), rad/s."""
    return natural_frequency(config, overlap).omega_0


__all__ = ["MinimumModel", "herman_contact_stiffness", "natural_frequency", "omega_0"]
