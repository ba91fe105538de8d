"""The kernel's public interface: its input bundles, the workspace allocator, the step entry
points for one system (:func:`run_steps`, used by ``Simulation.run``) and for a batch of them
(:func:`advance_batch`, used by the vector env).

The kernel (:func:`dem_core.engine.integrator.advance`) takes four bundles, named tuples of arrays
and scalars (Numba passes them as tuples, at no cost). Each mirrors the object that owns its arrays,
field for field, so building one is a getattr per field and a batch stacks them field by field
with a leading env axis:

* :class:`StateArrays` - the arrays of a :class:`~dem_core.engine.simulation.State` (mutated
  in place; the neighbour list with its springs, the ledger and the forcing are state too);
* :class:`BodyArrays` - the arrays of a :class:`~dem_core.configuration.system.Bodies` (read only);
* :class:`Parameters` - a System's scalars and contact tables, the box and the basal-rule index;
* :class:`Workspace` - what the kernel derives, scratches and reports: list rebuild buffers and
  per-pair constants, the large-body split and the wall candidates, the strips' tables, the last
  forces, counters and error slots. :func:`allocate_workspace` is the one place that knows
  their shapes.

The kernel's return codes (``OK``, ``NEED_CAPACITY``, ``NONFINITE``, ``PAIR_OVERLAP``,
``WALL_OVERLAP``) and the slots of ``State.ledger`` (``DRIVE_WORK``, ``BASAL``,
``NORMAL_DAMPING``, ``TANGENTIAL_DAMPING``, ``COULOMB_SLIP``) are re-exported here, with the
bundles: this module is the kernel's public face, :mod:`dem_core.engine.integrator` its inside.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..support.jit import njit
from ..support.jit_cache import guard
from ..support.notices import announce_compile
from ..support.schema import Number, validate
from .integrator import advance, advance_threaded
from .layout import (
    BASAL,
    COULOMB_SLIP,
    DRIVE_WORK,
    DRIVEN_LOG_SIZE,
    LEDGER_SIZE,
    NEED_CAPACITY,
    NONFINITE,
    NORMAL_DAMPING,
    OK,
    PAIR_CONST_SIZE,
    PAIR_OVERLAP,
    PART_SIZE,
    SHARE_SIZE,
    STATS_SIZE,
    TANGENTIAL_DAMPING,
    WALL_CONST_SIZE,
    WALL_OVERLAP,
)


def box_array(box) -> np.ndarray:
    """A System's ``box`` as kernels take it: float64 (x_lo, x_hi, y_lo, y_hi); zeros if None."""
    return np.array(box if box is not None else (0.0, 0.0, 0.0, 0.0), dtype=np.float64)


class StateArrays(NamedTuple):
    """The arrays of a :class:`~dem_core.engine.simulation.State`, in its field order."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    omega: np.ndarray
    held: np.ndarray
    wall_xi: np.ndarray
    counters: np.ndarray
    nbr_start: np.ndarray
    nbr_j: np.ndarray
    nbr_xi: np.ndarray
    x_ref: np.ndarray
    y_ref: np.ndarray
    ledger: np.ndarray
    ext_fx: np.ndarray
    ext_fy: np.ndarray
    drive: np.ndarray  # the drive's state (slots DRIVE_* of dem_core.physics.drive)

    @classmethod
    def of(cls, state) -> StateArrays:
        """The bundle of ``state`` (anything with these attributes: a State, or stacked rows)."""
        return cls(*(getattr(state, name) for name in cls._fields))


class BodyArrays(NamedTuple):
    """The arrays of a :class:`~dem_core.configuration.system.Bodies`, in its field order."""

    radius: np.ndarray
    height: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    kind: np.ndarray
    basal_static: np.ndarray
    basal_dynamic: np.ndarray
    fixed: np.ndarray

    @classmethod
    def of(cls, bodies) -> BodyArrays:
        return cls(*(getattr(bodies, name) for name in cls._fields))


class Parameters(NamedTuple):
    """A System's constants as the kernel reads them (see :meth:`of`)."""

    pair_Ec: np.ndarray  # [kind_i, kind_j] contact tables
    pair_g: np.ndarray
    pair_beta: np.ndarray
    pair_mu: np.ndarray
    wall_Ec: np.ndarray  # [kind] wall tables
    wall_g: np.ndarray
    wall_beta: np.ndarray
    wall_mu: np.ndarray
    has_walls: bool
    box: np.ndarray  # (x_lo, x_hi, y_lo, y_hi); zeros without walls
    dt: float
    gravity: float
    speed_threshold: float
    basal_rule: int  # index in basal.BASAL_RULES (integrator.BASAL_*)
    intruder_basal_rule: int  # the same for the intruder kind's bodies (= basal_rule if unset)
    spin_torque: bool
    max_overlap_ratio: float
    skin: float
    driven: int  # the body the drive acts on, -1 for none

    @classmethod
    def of(cls, system) -> Parameters:
        """The parameters of a :class:`~dem_core.configuration.system.System`, each scalar
        checked against its range (a value written into the System after it was built, e.g. a
        negative ``dt``, would otherwise run: backwards), the basal rules the indices the System
        resolved when it was built (:attr:`~dem_core.configuration.system.System.rule_indices`:
        no name is matched here)."""
        c = system.contacts
        scalars = {}
        for name, (tp, fine) in _SYSTEM_SCALARS.items():
            value = getattr(system, name)
            if not (type(value) is float and math.isfinite(value) and fine(value)):
                value = validate(tp, value, ValueError, f"system.{name}")  # the one-line error
            scalars[name] = float(value)
        return cls(
            c.pair_Ec, c.pair_g, c.pair_beta, c.pair_mu, c.wall_Ec, c.wall_g, c.wall_beta,
            c.wall_mu, system.box is not None, box_array(system.box), scalars["dt"],
            scalars["gravity"], scalars["speed_threshold"],
            *system.rule_indices, bool(system.spin_torque),
            scalars["max_overlap_ratio"], scalars["skin"], int(system.intruder),
        )  # fmt: skip


#: The ranges of a System's scalar constants (those of the config they come from): the type
#: that words the error, and the same test on a plain float (each run checks them: fast).
_SYSTEM_SCALARS = {
    "dt": (Number(0.0, lo_open=True), lambda v: v > 0.0),
    "gravity": (Number(0.0), lambda v: v >= 0.0),
    "speed_threshold": (Number(0.0), lambda v: v >= 0.0),
    "max_overlap_ratio": (Number(0.0, 1.0, lo_open=True), lambda v: 0.0 < v <= 1.0),
    "skin": (Number(0.0, lo_open=True), lambda v: v > 0.0),
}


class Workspace(NamedTuple):
    """Everything else the kernel reads or writes; :func:`allocate_workspace` sizes it."""

    # neighbour-list rebuild buffers and per-pair contact constants (capacity rows)
    start_b: np.ndarray
    nbr_j_b: np.ndarray
    nbr_xi_b: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    pair_const: np.ndarray
    # derived from the radii (neighbours.classify_large) and the positions (wall candidates)
    is_large: np.ndarray
    r_small_max: np.ndarray  # (1,)
    near_wall: np.ndarray
    n_near: np.ndarray  # (1,): near_wall[:n_near[0]] are the bodies that may touch a wall
    wall_const: np.ndarray  # (n, WALL_CONST_SIZE): row q, the contact constants of near_wall[q]
    # outputs: last-step counters (STATS_*), error slots, contact forces of the last step
    stats: np.ndarray
    driven_log: np.ndarray  # (DRIVEN_LOG_SIZE,) float64: the driven body's log (DL_*), cumulative
    err_i: np.ndarray
    err_f: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    tz: np.ndarray
    visc: np.ndarray
    dt_over_mass: np.ndarray  # (n,): dt / m per body, set at every call of the kernel
    # strips (their count is part.shape[0]): crossing-pair slots, the slots by partner, the
    # partners' shares, per-strip sums and errors
    pair_slot: np.ndarray
    in_start: np.ndarray
    in_m: np.ndarray
    in_body: np.ndarray
    share: np.ndarray
    part: np.ndarray
    strip_err_i: np.ndarray
    strip_err_f: np.ndarray

    @property
    def strips(self) -> int:
        return int(self.part.shape[-2])

    @property
    def capacity(self) -> int:
        return int(self.pair_const.shape[-2])

    def row(self, e: int) -> Workspace:
        """Env ``e``'s workspace in a stacked one (views)."""
        return Workspace(*(a[e] for a in self))


#: Per-body shape and dtype of every Workspace field, given (n, capacity, strips). Partner slots
#: and shares exist only with several strips (with one there is no crossing pair).
_WORKSPACE_SHAPES = {
    "start_b": (lambda n, c, s: (n + 1,), np.int64),
    "nbr_j_b": (lambda n, c, s: (c,), np.int64),
    "nbr_xi_b": (lambda n, c, s: (c,), np.float64),
    "pair_i": (lambda n, c, s: (c,), np.int64),
    "pair_j": (lambda n, c, s: (c,), np.int64),
    "pair_const": (lambda n, c, s: (c, PAIR_CONST_SIZE), np.float64),
    "is_large": (lambda n, c, s: (n,), np.bool_),
    "r_small_max": (lambda n, c, s: (1,), np.float64),
    "near_wall": (lambda n, c, s: (n,), np.int64),
    "n_near": (lambda n, c, s: (1,), np.int64),
    "wall_const": (lambda n, c, s: (n, WALL_CONST_SIZE), np.float64),
    "stats": (lambda n, c, s: (STATS_SIZE,), np.int64),
    "driven_log": (lambda n, c, s: (DRIVEN_LOG_SIZE,), np.float64),
    "err_i": (lambda n, c, s: (4,), np.int64),
    "err_f": (lambda n, c, s: (2,), np.float64),
    "fx": (lambda n, c, s: (n,), np.float64),
    "fy": (lambda n, c, s: (n,), np.float64),
    "tz": (lambda n, c, s: (n,), np.float64),
    "visc": (lambda n, c, s: (5, n), np.float64),
    "dt_over_mass": (lambda n, c, s: (n,), np.float64),
    "pair_slot": (lambda n, c, s: (c,), np.int64),
    "in_start": (lambda n, c, s: (n + 1,), np.int64),
    "in_m": (lambda n, c, s: (c if s > 1 else 0,), np.int64),
    "in_body": (lambda n, c, s: (c if s > 1 else 0,), np.int64),
    "share": (lambda n, c, s: (c if s > 1 else 0, SHARE_SIZE), np.float64),
    "part": (lambda n, c, s: (s, PART_SIZE), np.float64),
    "strip_err_i": (lambda n, c, s: (s, 4), np.int64),
    "strip_err_f": (lambda n, c, s: (s, 2), np.float64),
}
assert tuple(_WORKSPACE_SHAPES) == Workspace._fields
#: The fields sized by the list capacity, and by the strip count.
CAPACITY_FIELDS = ("nbr_j_b", "nbr_xi_b", "pair_i", "pair_j", "pair_const", "pair_slot", "in_m",
                   "in_body", "share")  # fmt: skip
STRIP_FIELDS = ("in_m", "in_body", "share", "part", "strip_err_i", "strip_err_f")


def allocate_workspace(
    n: int, capacity: int, strips: int = 1, n_envs: int | None = None
) -> Workspace:
    """A zeroed workspace for ``n`` bodies, ``capacity`` listed pairs and ``strips`` strips;
    with ``n_envs``, every array gets a leading env axis (row e for env e, see advance_batch)."""
    lead = () if n_envs is None else (int(n_envs),)
    return Workspace(
        *(np.zeros(lead + shape(n, capacity, strips), dtype=dtype)
          for shape, dtype in _WORKSPACE_SHAPES.values())
    )  # fmt: skip


def resize_workspace(
    work: Workspace, n: int, *, capacity: int | None = None, strips: int | None = None
) -> Workspace:
    """``work`` with its capacity- or strip-sized arrays reallocated (zeroed) for a new capacity
    or strip count; every other array (counters, wall candidates, last forces) is kept."""
    capacity = work.capacity if capacity is None else int(capacity)
    strips = work.strips if strips is None else int(strips)
    fresh = allocate_workspace(n, capacity, strips)
    changed = set(CAPACITY_FIELDS if capacity != work.capacity else ()) | set(
        STRIP_FIELDS if strips != work.strips else ()
    )
    return Workspace(*(getattr(fresh if name in changed else work, name) for name in work._fields))



def run_steps(
    state: StateArrays, bodies: BodyArrays, params: Parameters, work: Workspace, n_steps: int,
    *, threaded: bool = False,
) -> tuple[int, int]:  # fmt: skip
    """Advance one system by up to ``n_steps``: the step entry point (``Simulation.run``).

    ``threaded`` runs the strips (``work.strips``) on Numba's threads; the result is the same
    either way. Returns ``(code, steps_done)``, see :func:`advance`.
    """
    kernel = advance_threaded if threaded else advance
    announce_compile([kernel])  # the first call of a fresh install compiles for a minute
    return kernel(state, bodies, params, work, n_steps)


@njit
def _state_row(s, e):
    return StateArrays(
        s.x[e], s.y[e], s.vx[e], s.vy[e], s.omega[e], s.held[e], s.wall_xi[e], s.counters[e],
        s.nbr_start[e], s.nbr_j[e], s.nbr_xi[e], s.x_ref[e], s.y_ref[e], s.ledger[e],
        s.ext_fx[e], s.ext_fy[e], s.drive[e],
    )  # fmt: skip


@njit
def _bodies_row(b, e):
    return BodyArrays(
        b.radius[e], b.height[e], b.mass[e], b.inertia[e], b.kind[e], b.basal_static[e],
        b.basal_dynamic[e], b.fixed[e],
    )  # fmt: skip


@njit
def _work_row(k, e):
    return Workspace(
        k.start_b[e], k.nbr_j_b[e], k.nbr_xi_b[e], k.pair_i[e], k.pair_j[e], k.pair_const[e],
        k.is_large[e], k.r_small_max[e], k.near_wall[e], k.n_near[e],
        k.wall_const[e], k.stats[e],
        k.driven_log[e], k.err_i[e], k.err_f[e], k.fx[e], k.fy[e], k.tz[e], k.visc[e],
        k.dt_over_mass[e],
        k.pair_slot[e], k.in_start[e], k.in_m[e], k.in_body[e], k.share[e], k.part[e],
        k.strip_err_i[e], k.strip_err_f[e],
    )  # fmt: skip


@njit(parallel=True)
def advance_batch(active, codes, done, state, bodies, params, work, n_steps):
    """Advance every active system of a batch by ``n_steps`` (the batched entry point).

    ``state``, ``bodies`` and ``work`` are stacked bundles (every array with a leading env axis:
    row e is system e; ``allocate_workspace(..., n_envs=N)``), ``params`` is shared. The rows run
    on Numba's threads (``prange``), each through the serial :func:`advance` with its own strip
    (``work`` allocated with ``strips=1``). ``codes[e]``, ``done[e]``: the return code and steps
    done of system e (OK and ``n_steps`` if inactive).
    """
    n_envs = state.x.shape[0]
    for e in numba.prange(n_envs):
        if not active[e]:
            codes[e] = OK
            done[e] = n_steps
            continue
        code, d = advance(
            _state_row(state, e), _bodies_row(bodies, e), params, _work_row(work, e), n_steps
        )
        codes[e] = code
        done[e] = d


guard([advance_batch])  # it inlines the integrator: recompile when dem_core changes


__all__ = [
    "BASAL",
    "CAPACITY_FIELDS",
    "COULOMB_SLIP",
    "DRIVE_WORK",
    "LEDGER_SIZE",
    "NEED_CAPACITY",
    "NONFINITE",
    "NORMAL_DAMPING",
    "OK",
    "PAIR_OVERLAP",
    "TANGENTIAL_DAMPING",
    "WALL_OVERLAP",
    "STRIP_FIELDS",
    "BodyArrays",
    "Parameters",
    "StateArrays",
    "Workspace",
    "advance_batch",
    "allocate_workspace",
    "box_array",
    "resize_workspace",
    "run_steps",
]
