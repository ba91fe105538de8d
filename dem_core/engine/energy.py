"""Kinetic and elastic energy of a state, and the energy ledger (docs/model.md §7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..physics.contact import normal_elastic_energy, normal_stiffness
from ..support.jit import njit
from ..support.jit_cache import guard


@njit
def kinetic_energy(vx, vy, w, mass, inertia, fixed):
    """Translational and rotational kinetic energy, (E_trans, E_rot), in J."""
    e_t = 0.0
    e_r = 0.0
    for i in range(vx.shape[0]):
        if fixed[i]:
            continue
        e_t += 0.5 * mass[i] * (vx[i] * vx[i] + vy[i] * vy[i])
        e_r += 0.5 * inertia[i] * w[i] * w[i]
    return e_t, e_r


@njit
def elastic_energy(
    x, y, radius, height, kind, start, nbr_j, nbr_xi, pair_Ec, pair_g,
    has_walls, box, wall_xi, wall_Ec, wall_g,
):  # fmt: skip
    """Energy stored in the normal springs (Herman's law) and tangential springs, (E_n, E_t)."""
    e_n = 0.0
    e_t = 0.0
    n = x.shape[0]
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr_j[k]
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            r_sum = radius[i] + radius[j]
            delta = r_sum - np.sqrt(dx * dx + dy * dy)
            if delta <= 0.0:
                continue
            Ec = pair_Ec[kind[i], kind[j]]
            r_c = radius[i] * radius[j] / r_sum
            h_m = min(height[i], height[j])
            e_n += normal_elastic_energy(delta, r_c, h_m, Ec)
            k_t = 6.0 * pair_g[kind[i], kind[j]] * normal_stiffness(delta, r_c, h_m, Ec)
            e_t += 0.5 * k_t * nbr_xi[k] * nbr_xi[k]
    if has_walls:
        for i in range(n):
            gaps = (x[i] - box[0], box[1] - x[i], y[i] - box[2], box[3] - y[i])
            for wall in range(4):
                delta = radius[i] - gaps[wall]
                if delta <= 0.0:
                    continue
                Ec = wall_Ec[kind[i]]
                e_n += normal_elastic_energy(delta, radius[i], height[i], Ec)
                k_t = 6.0 * wall_g[kind[i]] * normal_stiffness(delta, radius[i], height[i], Ec)
                e_t += 0.5 * k_t * wall_xi[i, wall] * wall_xi[i, wall]
    return e_n, e_t


@dataclass(frozen=True)
class EnergyReport:
    """Energies (J) since the ledger was last reset, and the balance check.

    ``balance_error`` = drive work - (delta kinetic + delta elastic + dissipated); its relative
    value is taken against the drive work (or, without drive, the initial mechanical energy).
    """

    kinetic: float
    kinetic_rotational: float
    elastic_normal: float
    elastic_tangential: float
    drive_work: float
    dissipated_basal: float
    dissipated_normal_damping: float
    dissipated_tangential_damping: float
    dissipated_coulomb_slip: float
    initial_mechanical: float

    @property
    def mechanical(self) -> float:
        return (
            self.kinetic + self.kinetic_rotational + self.elastic_normal + self.elastic_tangential
        )

    @property
    def dissipated(self) -> float:
        return (
            self.dissipated_basal
            + self.dissipated_normal_damping
            + self.dissipated_tangential_damping
            + self.dissipated_coulomb_slip
        )

    @property
    def balance_error(self) -> float:
        return self.drive_work - (self.mechanical - self.initial_mechanical + self.dissipated)

    @property
    def relative_balance_error(self) -> float:
        scale = abs(self.drive_work) if self.drive_work != 0.0 else abs(self.initial_mechanical)
        return self.balance_error / scale if scale > 0.0 else 0.0

    def as_dict(self) -> dict[str, float]:
        out = {k: float(v) for k, v in vars(self).items()}
        out.update(
            mechanical=self.mechanical,
            dissipated=self.dissipated,
            balance_error=self.balance_error,
            relative_balance_error=self.relative_balance_error,
        )
        return out


# These kernels inline contact.py's law: flush their on-disk cache when it changes.
guard([elastic_energy, kinetic_energy])
