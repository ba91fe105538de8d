"""Near-intruder observables (docs/model.md §11): contact forces, local packing fraction,
coordination number, grain-grain contacts and contact-force sectors.

Everything is computed from the current state without changing it. The contact forces are the
ones :func:`dem_core.engine.integrator.advance` applies on the *next* step (it evaluates forces from
the positions, velocities and tangential springs before updating them): same contact law
(:func:`dem_core.physics.contact.contact_force` with the stored spring ``xi``), same neighbour list.
When the state's list is stale (a body moved more than skin/2 since the last rebuild, so
``advance`` would rebuild it first), a fresh list is built into local buffers with the history
carried over, exactly as ``advance`` would do, and the state's own list is left alone.

Public API (stable; used by the env and by the sweep metrics):

- :func:`contact_forces` -> :class:`ContactForces` (one row per touching pair or wall contact)
- :func:`intruder_contact_force` -> ``(fx, fy)``, the resultant contact force on the intruder
- :func:`intruder_sample`, :func:`near_intruder_sample`: a run's two samplings, each read at once
- :func:`local_packing_fraction`, :func:`coordination_number`, :func:`grain_contacts_within`,
  :func:`contact_force_sectors`

Each of the last four accepts ``forces=`` (a :class:`ContactForces` of the same state) to avoid
recomputing the contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..configuration.system import GRAIN
from ..engine.forces import pair_constants
from ..engine.kernel import BodyArrays, StateArrays
from ..engine.layout import (
    PAIR_CONST_SIZE,
    PC_DAMP_N,
    PC_DAMP_T,
    PC_K_SCALE,
    PC_KT_RATIO,
    PC_MU,
    PC_R_SUM,
    PC_X_SCALE,
)
from ..engine.simulation import Simulation
from ..physics.contact import pair_kinematics, scaled_contact_force
from ..physics.neighbors import grow, rebuild_list
from ..physics.walls import N_WALLS, wall_contact, wall_overlap
from ..support.jit import njit
from ..support.jit_cache import guard

#: Angular sectors of :func:`contact_force_sectors` (the run metrics' force sectors, the paper's
#: Fig. 7(a)).
N_SECTORS = 16
#: Radii of the near-intruder observables, in intruder diameters (paper Sec. IV C, Fig. 7): the
#: local packing fraction, the grain contacts and the force sectors within ``NEAR_RADIUS``, the
#: coordination number within ``Z_RADIUS``. Runs and the env's observation both use them.
NEAR_RADIUS = 2.5
Z_RADIUS = 2.0

#: ``ContactForces.j`` codes of the four lateral walls.
WALL_X_LO = -1
WALL_X_HI = -2
WALL_Y_LO = -3
WALL_Y_HI = -4


@dataclass(frozen=True)
class ContactForces:
    """Contacts of the current state, one row each (arrays of equal length).

    ``i`` < ``j`` for a pair; for a wall contact ``j`` is -1..-4 (x_lo, x_hi, y_lo, y_hi).
    ``fx``, ``fy``: the force on ``i`` (N; on ``j`` it is the opposite). ``fn``: its normal
    component along the unit vector from ``j`` to ``i`` (positive = repulsive; it can be
    slightly negative as a damped contact opens, docs/model.md §2.3), ``ft`` the tangential one,
    ``overlap`` the overlap delta (m), ``px``, ``py`` the contact point (m), on the line of
    centres at r - delta/2 from each centre.
    """

    i: np.ndarray
    j: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    overlap: np.ndarray
    px: np.ndarray
    py: np.ndarray

    def __len__(self) -> int:
        return int(self.i.shape[0])

    @property
    def magnitude(self) -> np.ndarray:
        """|F| of each contact (normal and tangential together), N."""
        return np.hypot(self.fx, self.fy)

    @property
    def is_pair(self) -> np.ndarray:
        return self.j >= 0


# ---------------------------------------------------------------------------------- kernels
@njit
def current_list(x, y, radius, is_large, skin, r_small_max, start, nbr_j, nbr_xi, stale):
    """The neighbour list ``advance`` would use for the next step: the state's, or a rebuilt copy.

    Returns ``(start, nbr_j, nbr_xi)``; the inputs are never modified.
    """
    if stale == 0:
        return start, nbr_j, nbr_xi
    # The kernel's own rebuild (springs carried, touching pairs first) on copies of the list; the
    # wall candidates and reference positions it also refreshes go to scratch.
    n = x.shape[0]
    cap = max(nbr_j.shape[0], 64)
    while True:
        start_c = start.copy()
        nbr_j_c = np.zeros(cap, dtype=np.int64)
        nbr_j_c[: nbr_j.shape[0]] = nbr_j
        nbr_xi_c = np.zeros(cap)
        nbr_xi_c[: nbr_xi.shape[0]] = nbr_xi
        n_pairs = rebuild_list(
            x, y, radius, is_large, skin, r_small_max, (start_c, nbr_j_c, nbr_xi_c),
            (np.zeros(n + 1, dtype=np.int64), np.zeros(cap, dtype=np.int64), np.zeros(cap),
             np.zeros(cap, dtype=np.int64), np.zeros(cap, dtype=np.int64)),
            (False, np.zeros(4), np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64)),
            (np.empty(n), np.empty(n)),
        )  # fmt: skip
        if n_pairs >= 0:
            return start_c, nbr_j_c, nbr_xi_c
        cap = grow(cap, -n_pairs)


@njit
def _write_row(ci, cj, out, m, i, j, F_n, F_t, nx, ny, delta, px, py):
    """Row m of the contact table: bodies, force on i (t = z x n), F_n, F_t, overlap, point."""
    ci[m] = i
    cj[m] = j
    out[0, m] = F_n * nx - F_t * ny
    out[1, m] = F_n * ny + F_t * nx
    out[2, m] = F_n
    out[3, m] = F_t
    out[4, m] = delta
    out[5, m] = px
    out[6, m] = py


@njit
def contacts_kernel(state, bodies, params, start, nbr_j, nbr_xi):
    """Rows (i, j, fx, fy, fn, ft, overlap, px, py) of every touching pair and wall contact.

    The force loop of :func:`dem_core.engine.forces.pair_contacts`, read-only: ``state``,
    ``bodies``, ``params`` are the kernel bundles, (``start``, ``nbr_j``, ``nbr_xi``) the neighbour
    list to use (:func:`current_list`); the walls are :func:`dem_core.physics.walls.wall_contact`'s.
    """
    x, y, vx, vy, w = state.x, state.y, state.vx, state.vy, state.omega
    radius, height, mass, kind, fixed = (
        bodies.radius, bodies.height, bodies.mass, bodies.kind, bodies.fixed
    )
    has_walls, dt = params.has_walls, params.dt
    n = x.shape[0]
    cap = start[n] + (4 * n if has_walls else 0)
    ci = np.empty(cap, dtype=np.int64)
    cj = np.empty(cap, dtype=np.int64)
    out = np.empty((7, cap))
    pc = np.empty((start[n], PAIR_CONST_SIZE))  # the kernel's per-pair constants (bound unused)
    pair_constants(
        start, nbr_j, radius, height, mass, fixed, kind, params.pair_Ec, params.pair_g,
        params.pair_beta, params.pair_mu, 1.0, pc,
    )  # fmt: skip
    m = 0
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr_j[k]
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            r_sum = pc[k, PC_R_SUM]
            d2 = dx * dx + dy * dy
            if d2 >= r_sum * r_sum:
                continue
            d = math.sqrt(d2)
            delta = r_sum - d
            nx, ny, _tx, _ty, c_i, _c_j, v_n, u_t = pair_kinematics(  # as advance, bit for bit
                dx, dy, d, delta, radius[i], radius[j], vx[i], vy[i], w[i], vx[j], vy[j], w[j]
            )
            F_n, F_t, _xi, _fdn, _fdt, _ds, _sl = scaled_contact_force(
                delta, v_n, u_t, nbr_xi[k], pc[k, PC_X_SCALE], pc[k, PC_K_SCALE],
                pc[k, PC_KT_RATIO], pc[k, PC_DAMP_N], pc[k, PC_DAMP_T], pc[k, PC_MU], dt,
            )  # fmt: skip
            _write_row(ci, cj, out, m, i, j, F_n, F_t, nx, ny, delta, x[i] - c_i * nx,
                       y[i] - c_i * ny)  # fmt: skip
            m += 1
    if has_walls:
        for i in range(n):
            for wall in range(N_WALLS):
                delta = wall_overlap(x[i], y[i], radius[i], params.box, wall)
                if delta <= 0.0:
                    continue
                ki = kind[i]
                nx, ny, c_i, F_n, F_t, _xi, _fdn, _fdt, _ds, _sl = wall_contact(
                    wall, delta, vx[i], vy[i], w[i], state.wall_xi[i, wall], radius[i], height[i],
                    mass[i], params.wall_Ec[ki], params.wall_g[ki], params.wall_beta[ki],
                    params.wall_mu[ki], dt,
                )  # fmt: skip
                _write_row(ci, cj, out, m, i, -(wall + 1), F_n, F_t, nx, ny, delta,
                           x[i] - c_i * nx, y[i] - c_i * ny)  # fmt: skip
                m += 1
    return ci[:m].copy(), cj[:m].copy(), out[:, :m].copy()


@njit
def circle_overlap_area(d, R, r):
    """Area of the intersection of circles of radii R and r whose centres are d apart."""
    if d >= R + r:
        return 0.0
    if d <= abs(R - r):
        s = min(R, r)
        return math.pi * s * s
    a = (d * d + r * r - R * R) / (2.0 * d * r)
    b = (d * d + R * R - r * r) / (2.0 * d * R)
    a = min(1.0, max(-1.0, a))
    b = min(1.0, max(-1.0, b))
    k = (-d + r + R) * (d + r - R) * (d - r + R) * (d + r + R)
    return r * r * math.acos(a) + R * R * math.acos(b) - 0.5 * math.sqrt(max(k, 0.0))


@njit
def _chord_integral(R, lo, hi):
    """Integral of sqrt(R^2 - x^2) over [lo, hi] (clipped to [-R, R])."""
    lo = max(lo, -R)
    hi = min(hi, R)
    if hi <= lo:
        return 0.0
    s_hi = math.sqrt(max(R * R - hi * hi, 0.0))
    s_lo = math.sqrt(max(R * R - lo * lo, 0.0))
    g_hi = hi * s_hi + R * R * math.asin(min(1.0, max(-1.0, hi / R)))
    g_lo = lo * s_lo + R * R * math.asin(min(1.0, max(-1.0, lo / R)))
    return 0.5 * (g_hi - g_lo)


@njit
def _quadrant_area(R, X, Y):
    """Area of the centred circle of radius R intersected with {x <= X, y <= Y}."""
    hi = min(X, R)
    if hi <= -R or Y <= -R:
        return 0.0
    if Y >= R:
        return 2.0 * _chord_integral(R, -R, hi)
    xc = math.sqrt(R * R - Y * Y)
    # |x| < xc: the column spans y in [-s, Y] -> s + Y; |x| >= xc: [-s, s] if Y > 0, else empty.
    area = _chord_integral(R, -xc, min(hi, xc)) + Y * max(0.0, min(hi, xc) + xc)
    if Y > 0.0:
        area += 2.0 * (_chord_integral(R, -R, min(hi, -xc)) + _chord_integral(R, xc, hi))
    return area


@njit
def circle_box_area(cx, cy, R, x_lo, x_hi, y_lo, y_hi):
    """Exact area of the circle (cx, cy, R) inside the box [x_lo, x_hi] x [y_lo, y_hi]."""
    a, b, c, d = x_lo - cx, x_hi - cx, y_lo - cy, y_hi - cy
    return (
        _quadrant_area(R, b, d) - _quadrant_area(R, a, d) - _quadrant_area(R, b, c)
        + _quadrant_area(R, a, c)
    )  # fmt: skip


@njit
def packing_fraction_kernel(x, y, radius, kind, cx, cy, R, include_intruder, area):
    """Sum of disk areas inside the circle (cx, cy, R), divided by ``area``."""
    total = 0.0
    for i in range(x.shape[0]):
        if not include_intruder and kind[i] != GRAIN:
            continue
        d = math.hypot(x[i] - cx, y[i] - cy)
        total += circle_overlap_area(d, R, radius[i])
    return total / area


@njit
def coordination_kernel(ci, cj, x, y, kind, cx, cy, R):
    """Mean contacts (grain-grain and grain-intruder) per grain with its centre within R."""
    n = x.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for m in range(ci.shape[0]):
        j = cj[m]
        if j < 0:
            continue
        i = ci[m]
        counts[i] += 1
        counts[j] += 1
    R2 = R * R
    members = 0
    total = 0
    for i in range(n):
        if kind[i] != GRAIN:
            continue
        dx = x[i] - cx
        dy = y[i] - cy
        if dx * dx + dy * dy <= R2:
            members += 1
            total += counts[i]
    return total / members if members > 0 else 0.0


@njit
def grain_contacts_kernel(ci, cj, px, py, kind, cx, cy, R):
    """Number of grain-grain contacts whose contact point lies within R of (cx, cy)."""
    R2 = R * R
    count = 0
    for m in range(ci.shape[0]):
        j = cj[m]
        if j < 0 or kind[ci[m]] != GRAIN or kind[j] != GRAIN:
            continue
        dx = px[m] - cx
        dy = py[m] - cy
        if dx * dx + dy * dy <= R2:
            count += 1
    return count


@njit
def sectors_kernel(ci, cj, fx, fy, px, py, kind, cx, cy, R, n_sectors):
    """Summed |F| of grain-grain contacts within R, by angle of the contact point (sector 0 on
    +x, counter-clockwise)."""
    out = np.zeros(n_sectors)
    R2 = R * R
    width = 2.0 * math.pi / n_sectors
    for m in range(ci.shape[0]):
        j = cj[m]
        if j < 0 or kind[ci[m]] != GRAIN or kind[j] != GRAIN:
            continue
        dx = px[m] - cx
        dy = py[m] - cy
        if dx * dx + dy * dy > R2:
            continue
        angle = math.atan2(dy, dx) + 0.5 * width
        s = int(math.floor(angle / width)) % n_sectors
        out[s] += math.sqrt(fx[m] * fx[m] + fy[m] * fy[m])
    return out


@njit
def neighbourhood_kernel(
    state, bodies, params, is_large, r_small_max, cx, cy, phi_radius, phi_area, z_radius,
    sector_radius, n_sectors,
):  # fmt: skip
    """Local packing fraction, coordination number, grain-grain contact count and force sectors
    around (cx, cy), with one contact pass. Returns ``(phi, Z, n_contacts, sectors)``.

    ``state``, ``bodies``, ``params``: the kernel bundles (:mod:`dem_core.engine.kernel`);
    ``is_large``, ``r_small_max``: the workspace's large-body split, for a list rebuild if the
    state's is stale.
    """
    x, y, radius, kind = state.x, state.y, bodies.radius, bodies.kind
    s, nj, xi = current_list(
        x, y, radius, is_large, params.skin, r_small_max, state.nbr_start, state.nbr_j,
        state.nbr_xi, state.counters[1],
    )  # fmt: skip
    ci, cj, f = contacts_kernel(state, bodies, params, s, nj, xi)
    phi = packing_fraction_kernel(x, y, radius, kind, cx, cy, phi_radius, True, phi_area)
    z = coordination_kernel(ci, cj, x, y, kind, cx, cy, z_radius)
    nc = grain_contacts_kernel(ci, cj, f[5], f[6], kind, cx, cy, sector_radius)
    sectors = sectors_kernel(ci, cj, f[0], f[1], f[5], f[6], kind, cx, cy, sector_radius,
                             n_sectors)
    return phi, z, nc, sectors


# Recompile the cached kernels above when dem_core's sources (their callees) change.
guard(
    [current_list, contacts_kernel, circle_overlap_area, _chord_integral, _quadrant_area,
     circle_box_area, packing_fraction_kernel, coordination_kernel, grain_contacts_kernel,
     sectors_kernel, neighbourhood_kernel]
)  # fmt: skip


# ---------------------------------------------------------------------------------- Python API
def _list_args(sim: Simulation) -> tuple:
    st = sim.state
    return (
        st.x, st.y, sim.system.bodies.radius, sim.is_large, sim.system.skin, sim.r_small_max,
        st.nbr_start, st.nbr_j, st.nbr_xi, int(st.counters[1]),
    )  # fmt: skip


def contact_forces(sim: Simulation) -> ContactForces:
    """Every touching pair and wall contact of the current state, with the force ``advance``
    would apply on the next step. The state is not changed."""
    start, nbr_j, nbr_xi = current_list(*_list_args(sim))
    ci, cj, f = contacts_kernel(
        StateArrays.of(sim.state), BodyArrays.of(sim.system.bodies), sim.parameters(), start,
        nbr_j, nbr_xi,
    )  # fmt: skip
    return ContactForces(
        i=ci, j=cj, fx=f[0], fy=f[1], fn=f[2], ft=f[3], overlap=f[4], px=f[5], py=f[6]
    )


def body_forces(forces: ContactForces, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Resultant contact force (fx, fy) on each of ``n`` bodies (what ``advance`` sums)."""
    fx = np.bincount(forces.i, weights=forces.fx, minlength=n)
    fy = np.bincount(forces.i, weights=forces.fy, minlength=n)
    pair = forces.is_pair
    fx -= np.bincount(forces.j[pair], weights=forces.fx[pair], minlength=n)
    fy -= np.bincount(forces.j[pair], weights=forces.fy[pair], minlength=n)
    return fx, fy


def intruder_contact_force(
    sim: Simulation, *, forces: ContactForces | None = None
) -> tuple[float, float]:
    """Resultant contact force (N) on the intruder from grains and walls."""
    k = sim.system.intruder
    if k < 0:
        raise ValueError("intruder_contact_force: this system has no intruder")
    f = contact_forces(sim) if forces is None else forces
    on_i = f.i == k
    on_j = f.j == k
    return (
        float(f.fx[on_i].sum() - f.fx[on_j].sum()),
        float(f.fy[on_i].sum() - f.fy[on_j].sum()),
    )


class IntruderSample(NamedTuple):
    """One reading of the intruder (:func:`intruder_sample`): position (m), velocity (m/s), the
    drive force and the resultant contact force from grains and walls (N)."""

    x: float
    y: float
    vx: float
    vy: float
    fhx: float
    fhy: float
    fcx: float
    fcy: float


def intruder_sample(sim: Simulation) -> IntruderSample:
    """The intruder's position, velocity, drive force and contact force, read at once."""
    x, y = sim.intruder_position
    vx, vy = sim.intruder_velocity
    fhx, fhy = sim.drive_force()
    fcx, fcy = intruder_contact_force(sim)
    return IntruderSample(x, y, vx, vy, fhx, fhy, fcx, fcy)


class NearIntruderSample(NamedTuple):
    """One reading of the near-intruder observables (:func:`near_intruder_sample`)."""

    sectors: np.ndarray  # summed |F| of the grain-grain contacts per sector (N)
    grain_contacts: int
    local_packing_fraction: float  # clipped to the box
    Z: float


def near_intruder_sample(
    sim: Simulation, center, radius: float, z_radius: float, n_sectors: int = N_SECTORS
) -> NearIntruderSample:
    """The near-intruder observables around ``center``, the contact forces computed once: the
    force sectors and grain-grain contacts within ``radius``, the local packing fraction within
    ``radius`` clipped to the box (a circle reaching past a wall is not diluted by the outside),
    the coordination number within ``z_radius``."""
    f = contact_forces(sim)
    return NearIntruderSample(
        sectors=contact_force_sectors(sim, center, radius, n_sectors, forces=f),
        grain_contacts=grain_contacts_within(sim, center, radius, forces=f),
        local_packing_fraction=local_packing_fraction(sim, center, radius, clip_to_box=True),
        Z=coordination_number(sim, center, z_radius, forces=f),
    )


def _centre(center) -> tuple[float, float]:
    cx, cy = (float(v) for v in center)
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise ValueError(f"center = {center!r}: must be finite")
    return cx, cy


def _radius(radius: float) -> float:
    R = float(radius)
    if not (math.isfinite(R) and R > 0.0):
        raise ValueError(f"radius = {radius!r}: must be finite and > 0")
    return R


def local_packing_fraction(
    sim: Simulation,
    center,
    radius: float,
    *,
    include_intruder: bool = True,
    clip_to_box: bool = False,
) -> float:
    """Exact area of the disks inside the circle (center, radius), divided by the circle's area.

    Disks are intersected with the circle exactly (lens areas); the small overlaps between soft
    disks are counted twice. With ``clip_to_box`` the denominator is the part of the circle
    inside the box instead (exact), so that a circle reaching past a wall is not diluted.
    """
    cx, cy = _centre(center)
    R = _radius(radius)
    area = math.pi * R * R
    if clip_to_box and sim.system.box is not None:
        area = circle_box_area(cx, cy, R, *sim.system.box)
    b = sim.system.bodies
    return float(
        packing_fraction_kernel(
            sim.state.x, sim.state.y, b.radius, b.kind, cx, cy, R, include_intruder, area
        )
    )


def coordination_number(
    sim: Simulation, center, radius: float, *, forces: ContactForces | None = None
) -> float:
    """Mean number of contacts (with grains or the intruder) of the grains whose centre lies
    within ``radius`` of ``center``; 0.0 if there are none. Wall contacts are not counted."""
    cx, cy = _centre(center)
    R = _radius(radius)
    f = contact_forces(sim) if forces is None else forces
    st = sim.state
    return float(coordination_kernel(f.i, f.j, st.x, st.y, sim.system.bodies.kind, cx, cy, R))


def grain_contacts_within(
    sim: Simulation, center, radius: float, *, forces: ContactForces | None = None
) -> int:
    """Number of grain-grain contacts whose contact point lies within ``radius`` of ``center``."""
    cx, cy = _centre(center)
    R = _radius(radius)
    f = contact_forces(sim) if forces is None else forces
    return int(grain_contacts_kernel(f.i, f.j, f.px, f.py, sim.system.bodies.kind, cx, cy, R))


def contact_force_sectors(
    sim: Simulation,
    center,
    radius: float,
    n_sectors: int = N_SECTORS,
    *,
    forces: ContactForces | None = None,
) -> np.ndarray:
    """Summed |F| (N) of the grain-grain contacts whose contact point lies within ``radius``,
    binned by the angle of the contact point about ``center``: sector k covers
    [(k - 1/2), (k + 1/2)) x 2 pi / n_sectors, so sector 0 is centred on +x; counter-clockwise."""
    if int(n_sectors) < 1:
        raise ValueError(f"n_sectors = {n_sectors!r}: must be >= 1")
    cx, cy = _centre(center)
    R = _radius(radius)
    f = contact_forces(sim) if forces is None else forces
    return sectors_kernel(
        f.i, f.j, f.fx, f.fy, f.px, f.py, sim.system.bodies.kind, cx, cy, R, int(n_sectors)
    )


def intruder_diameter(sim: Simulation) -> float:
    """2 x the intruder's radius (m), the length scale of the near-intruder regions."""
    k = sim.system.intruder
    if k < 0:
        raise ValueError("this system has no intruder")
    return 2.0 * float(sim.system.bodies.radius[k])


__all__ = [
    "NEAR_RADIUS",
    "N_SECTORS",
    "Z_RADIUS",
    "WALL_X_HI",
    "WALL_X_LO",
    "WALL_Y_HI",
    "WALL_Y_LO",
    "ContactForces",
    "IntruderSample",
    "NearIntruderSample",
    "body_forces",
    "circle_box_area",
    "circle_overlap_area",
    "contact_force_sectors",
    "contact_forces",
    "coordination_number",
    "grain_contacts_within",
    "intruder_contact_force",
    "intruder_diameter",
    "intruder_sample",
    "local_packing_fraction",
    "near_intruder_sample",
    "neighbourhood_kernel",
]
