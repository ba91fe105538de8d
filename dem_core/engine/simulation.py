"""The public simulator: a :class:`State` of plain arrays and a :class:`Simulation` that runs it.

    sim = Simulation(system, x, y)        # bodies at rest
    sim.set_drive(F0=0.8, omega=100.0)     # |F0 cos wt| i + F0 sin wt j on the intruder
    sim.run(10_000)                        # one Numba call; raises SimulationError on blow-up
    sim.energy().relative_balance_error    # energy bookkeeping since the start

The drive's phase is integrated continuously: ``set_drive(omega=...)`` changes the frequency from
the current phase on, so the force never jumps. Time is ``step * dt`` (an integer step count), so
splitting a run into several ``run`` calls gives the same trajectory bit for bit.
"""

from __future__ import annotations

import copy as _copy
import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from ..configuration.system import System
from ..configuration.timestep import check_system_time_step
from ..physics.drive import (
    DRIVE_F0,
    DRIVE_OMEGA,
    DRIVE_PHASE_REF,
    DRIVE_STEP_REF,
    drive_force,
    drive_off,
    drive_phase,
)
from ..physics.neighbors import classify_large, grow, initial_capacity
from ..physics.walls import build_wall_candidates
from ..support.schema import Integer, Number, validate
from . import layout as _k
from .energy import EnergyReport, elastic_energy, kinetic_energy
from .forces import rebuild_neighbour_list
from .kernel import (
    BodyArrays,
    Parameters,
    StateArrays,
    Workspace,
    allocate_workspace,
    box_array,
    resize_workspace,
    run_steps,
)

# argument types of the public methods (dem_core.support.schema): None and NaN named as such
_OPTIONAL_NON_NEGATIVE = Number(0.0, optional=True)
_OPTIONAL_FINITE = Number(optional=True)
_FINITE = Number()
_COUNT = Integer(0)


class SimulationError(RuntimeError):
    """The simulation left its domain of validity (NaN/inf, or an overlap beyond the bound)."""

    def __init__(
        self,
        message: str,
        *,
        step: int,
        bodies: tuple[int, ...],
        value: float,
        field: str | None = None,
    ):
        super().__init__(message)
        self.step = step
        self.bodies = bodies
        self.value = value
        self.field = field  # the non-finite state field ("x", "vy", "omega", ...), if that


@dataclass
class State:
    """Dynamic state (float64 arrays of length n unless noted), mutated in place by `run`."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    omega: np.ndarray  # spin about z, rad/s
    held: np.ndarray  # uint8: held by static basal friction during the last step
    wall_xi: np.ndarray  # (n, 4) tangential springs against the walls x_lo, x_hi, y_lo, y_hi
    counters: np.ndarray  # int64 [step, neighbour-list rebuild needed]
    # half neighbour list (CSR) with one tangential spring per listed pair
    nbr_start: np.ndarray
    nbr_j: np.ndarray
    nbr_xi: np.ndarray
    x_ref: np.ndarray  # positions at the last rebuild
    y_ref: np.ndarray
    ledger: np.ndarray  # cumulative energies, see layout's ledger slots
    # forcing
    ext_fx: np.ndarray
    ext_fy: np.ndarray
    drive: np.ndarray  # the drive's state, slots DRIVE_* of dem_core.physics.drive
    initial_mechanical: float = 0.0

    @property
    def step(self) -> int:
        return int(self.counters[0])

    @property
    def n_pairs(self) -> int:
        return int(self.nbr_start[-1])


def init_state(system: System, x, y, vx=None, vy=None, omega=None) -> State:
    """A state with the given positions (and velocities, default rest), drive off."""
    n = system.n
    x = np.array(x, dtype=np.float64).reshape(n)
    y = np.array(y, dtype=np.float64).reshape(n)

    def vec(v):
        return np.zeros(n) if v is None else np.array(v, dtype=np.float64).reshape(n)

    cap = initial_capacity(n)
    return State(
        x=x,
        y=y,
        vx=vec(vx),
        vy=vec(vy),
        omega=vec(omega),
        held=np.zeros(n, dtype=np.uint8),
        wall_xi=np.zeros((n, 4)),
        counters=np.array([0, 1], dtype=np.int64),
        nbr_start=np.zeros(n + 1, dtype=np.int64),
        nbr_j=np.zeros(cap, dtype=np.int64),
        nbr_xi=np.zeros(cap),
        x_ref=x.copy(),
        y_ref=y.copy(),
        ledger=np.zeros(_k.LEDGER_SIZE),
        ext_fx=np.zeros(n),
        ext_fy=np.zeros(n),
        drive=drive_off(),
    )


@dataclass
class StepStats:
    contacts: int
    sliding_contacts: int
    held_bodies: int
    neighbour_rebuilds: int


@dataclass(frozen=True)
class DrivenLog:
    """The driven body (the intruder) at every step since the log was last reset.

    Kept by the kernel at each step, so that nothing between samples is missed: ``steps``
    counted, ``held_steps`` on which basal friction held (or stopped) it, ``first_fast_step``
    (the step index of the first step that ended above the speed threshold v', -1 if none) and
    ``max_speed`` (m/s, the largest speed at the end of a step).
    """

    steps: int
    held_steps: int
    first_fast_step: int
    max_speed: float

    @property
    def unheld_fraction(self) -> float:
        """Fraction of the counted steps on which it was not held (nan before any step)."""
        return 1.0 - self.held_steps / self.steps if self.steps else float("nan")


class Simulation:
    """A system and its state, advanced by :meth:`run`."""

    def __init__(
        self,
        system: System,
        x,
        y,
        vx=None,
        vy=None,
        omega=None,
        *,
        state=None,
        strips: int = 1,
        workspace: Workspace | None = None,
    ):
        """``workspace``: the kernel's workspace to use (:func:`~dem_core.engine.kernel.
        allocate_workspace` for ``system.n`` bodies and the state's list capacity), e.g. a row of
        a batch's stacked one; by default the simulation allocates its own. Its derived tables
        (large bodies, wall candidates) are filled here."""
        self.system = system
        self.state = state if state is not None else init_state(system, x, y, vx, vy, omega)
        self._validate()
        n, cap = system.n, self.state.nbr_j.shape[0]
        if workspace is None:
            workspace = allocate_workspace(n, cap, 1)
        elif workspace.fx.shape != (n,) or workspace.capacity != cap:
            raise ValueError(
                f"workspace: sized for {workspace.fx.shape[0]} bodies and {workspace.capacity} "
                f"pairs, the system has {n} bodies and a list capacity of {cap}"
            )
        self._work = workspace
        self._classify_bodies()
        self.strips = strips
        self._update_wall_candidates()
        if state is None:
            self.state.initial_mechanical = self.mechanical_energy()

    # ------------------------------------------------------------------ set-up
    def _validate(self) -> None:
        s, st = self.system, self.state
        if not (math.isfinite(s.dt) and s.dt > 0):
            raise ValueError(f"dt = {s.dt!r}: must be finite and > 0")
        # the rules were resolved when the System was built; one written into it since is now
        s.rule_indices  # noqa: B018 (read for its check)
        for name in ("x", "y", "vx", "vy", "omega"):
            a = getattr(st, name)
            if not np.all(np.isfinite(a)):
                i = int(np.flatnonzero(~np.isfinite(a))[0])
                raise ValueError(f"state.{name}[{i}] = {a[i]!r}: must be finite")
        if s.box is not None:
            x_lo, x_hi, y_lo, y_hi = s.box
            # A body may touch a wall elastically, but by less than the overlap guard allows.
            r = s.bodies.radius * (1.0 - s.max_overlap_ratio)
            bad = (st.x - r < x_lo) | (st.x + r > x_hi) | (st.y - r < y_lo) | (st.y + r > y_hi)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"body {i} at ({st.x[i]:.6g}, {st.y[i]:.6g}) with radius "
                    f"{s.bodies.radius[i]:.6g} lies outside the box x in [{x_lo:.6g}, {x_hi:.6g}],"
                    f" y in [{y_lo:.6g}, {y_hi:.6g}] (it may overlap a wall by at most "
                    f"max_overlap_ratio = {s.max_overlap_ratio} of its radius)"
                )

    def _classify_bodies(self) -> None:
        is_large, r_small_max = classify_large(self.system.bodies.radius)
        self._work.is_large[...] = is_large
        self._work.r_small_max[0] = r_small_max

    @property
    def workspace(self) -> Workspace:
        """The kernel's workspace (:class:`~dem_core.engine.kernel.Workspace`): derived tables,
        scratch and the last step's outputs. Replaced when the list grows or ``strips`` changes."""
        return self._work

    @property
    def is_large(self) -> np.ndarray:
        """Bodies the neighbour list treats as large (r > 2 x the median radius)."""
        return self._work.is_large

    @property
    def r_small_max(self) -> float:
        """The largest radius among the bodies that are not large."""
        return float(self._work.r_small_max[0])

    @property
    def box_array(self) -> np.ndarray:
        """The box as a float64 array (x_lo, x_hi, y_lo, y_hi); zeros without walls."""
        return box_array(self.system.box)

    def parameters(self) -> Parameters:
        """The system's constants as the kernel reads them (the basal rule names as indices)."""
        return Parameters.of(self.system)

    @property
    def strips(self) -> int:
        """Index strips the kernel splits the bodies into: with more than one strip and more than
        one Numba thread (``numba.set_num_threads``), the strips run on the threads.

        A run with a given strip count is bitwise the same on any number of threads; the strip
        count changes the order of the crossing pairs' force sums, so runs with different counts
        differ at round-off.
        """
        return self._work.strips

    @strips.setter
    def strips(self, value: int) -> None:
        value = validate(Integer(1, self.system.n), value, ValueError, "strips")
        if int(value) != self._work.strips:
            self._work = resize_workspace(self._work, self.system.n, strips=int(value))

    def _update_wall_candidates(self) -> None:
        """Bodies that may touch a wall before the next rebuild (the kernel refreshes it too)."""
        if self.system.box is not None:
            st = self.state
            w = self._work
            w.n_near[0] = build_wall_candidates(
                st.x, st.y, self.system.bodies.radius, self.box_array, self.system.skin,
                w.near_wall,
            )  # fmt: skip

    def _grow_list(self, needed: int) -> None:
        st = self.state
        cap = grow(st.nbr_j.shape[0], needed)
        for name in ("nbr_j", "nbr_xi"):
            old = getattr(st, name)
            new = np.zeros(cap, dtype=old.dtype)
            new[: old.shape[0]] = old
            setattr(st, name, new)
        self._work = resize_workspace(self._work, self.system.n, capacity=cap)

    def radii_changed(self) -> None:
        """Call after editing ``system.bodies.radius`` in place (e.g. to grow a packing)."""
        self._classify_bodies()
        self.state.counters[1] = 1

    # ------------------------------------------------------------------ forcing
    @property
    def time(self) -> float:
        return self.state.step * self.system.dt

    def drive_phase(self) -> float:
        """Current phase theta of the drive, F = |F0 cos theta| i + F0 sin theta j."""
        return float(drive_phase(self.state.drive, self.state.step, self.system.dt))

    @property
    def drive_amplitude(self) -> float:
        """The drive's amplitude F0 (N); 0 when off."""
        return float(self.state.drive[DRIVE_F0])

    @property
    def drive_omega(self) -> float:
        """The drive's angular frequency omega (rad/s)."""
        return float(self.state.drive[DRIVE_OMEGA])

    def set_drive(
        self, F0: float | None = None, omega: float | None = None, phase: float | None = None
    ) -> None:
        """Set the oscillating force on the intruder; unspecified values are kept.

        Without ``phase`` the new frequency continues from the current phase (no jump). A
        constant-direction force at angle a is ``set_drive(F0, omega=0, phase=a)``.
        """
        if self.system.intruder < 0:
            raise ValueError("set_drive: this system has no intruder (System.intruder = -1)")
        # A negative amplitude is the same force as a phase shift of pi, a negative omega the
        # same sinusoid run backwards; every other entry point (configs, sweeps, the CLI, the
        # env) rejects both, so they are refused here too.
        F0 = validate(_OPTIONAL_NON_NEGATIVE, F0, ValueError, "set_drive: F0")
        omega = validate(_OPTIONAL_NON_NEGATIVE, omega, ValueError, "set_drive: omega")
        phase = validate(_OPTIONAL_FINITE, phase, ValueError, "set_drive: phase")
        d = self.state.drive
        current = self.drive_phase()
        if F0 is not None:
            d[DRIVE_F0] = F0
        if omega is not None:
            d[DRIVE_OMEGA] = omega
        d[DRIVE_PHASE_REF] = current if phase is None else phase
        d[DRIVE_STEP_REF] = self.state.step

    def drive_force(self) -> tuple[float, float]:
        """The drive force (N) that the next step applies
        (:func:`dem_core.physics.drive.drive_force`)."""
        fx, fy = drive_force(self.state.drive, self.state.step, self.system.dt)
        return float(fx), float(fy)

    def set_basal_rule(self, rule: str, intruder_rule: str | None = None) -> None:
        """Run the next steps under basal rule ``rule`` (a name in ``BASAL_RULES``), the intruder
        kind's bodies under ``intruder_rule`` (None: ``rule`` too)."""
        # a new System, which resolves (checks) the names once, naming these arguments; the next
        # run builds its kernel parameters from it. A System is constant, and a template another
        # simulation shares is left as it was
        self.system = replace(self.system, basal_rule=rule, intruder_basal_rule=intruder_rule,
                              rule_fields=("basal_rule", "intruder_basal_rule"))  # fmt: skip

    def set_time_step(self, dt: float) -> None:
        """Run the next steps with time step ``dt`` (s). The drive's phase continues from the
        current step (it is re-anchored there), so the force does not jump. ``dt`` must be
        finite, > 0 and resolve the system's contacts (the bound a configuration's
        ``time_step`` is held to); a ``ValueError`` naming ``dt`` and the range otherwise."""
        dt = check_system_time_step(self.system, dt, "set_time_step: dt")
        d = self.state.drive
        d[DRIVE_PHASE_REF] = self.drive_phase()
        d[DRIVE_STEP_REF] = self.state.step
        # a new System, as in set_basal_rule; its rules are the old one's: not matched again
        self.system = self.system.with_(dt=dt)

    def set_external_force(self, body: int, fx: float, fy: float) -> None:
        """A constant force (N) on one body's centre, applied every step until changed."""
        body = validate(Integer(0, self.system.n - 1), body, ValueError, "set_external_force: body")
        fx = validate(_FINITE, fx, ValueError, "set_external_force: fx")
        fy = validate(_FINITE, fy, ValueError, "set_external_force: fy")
        self.state.ext_fx[body] = fx
        self.state.ext_fy[body] = fy

    # ------------------------------------------------------------------ running
    def run(self, n_steps: int) -> StepStats:
        """Advance by ``n_steps`` steps. Raises :class:`SimulationError` on NaN or overlap."""
        remaining = validate(_COUNT, n_steps, ValueError, "run: n_steps")
        params = self.parameters()  # the System (its rules, its dt) may be another one now
        bodies = BodyArrays.of(self.system.bodies)
        while remaining > 0:
            threaded = self.strips > 1 and numba.get_num_threads() > 1
            code, done = run_steps(
                StateArrays.of(self.state), bodies, params, self._work, remaining,
                threaded=threaded,
            )  # fmt: skip
            remaining -= done
            if code == _k.OK:
                break
            if code == _k.NEED_CAPACITY:
                self._grow_list(int(self._work.err_i[0]))
                continue
            self.raise_error(code)
        return self.stats()

    def raise_error(self, code: int) -> None:
        """Raise the :class:`SimulationError` of a kernel return code (NONFINITE, PAIR_OVERLAP,
        WALL_OVERLAP), from the error slots of the workspace."""
        step, i, j = (int(v) for v in self._work.err_i[:3])
        value, bound = (float(v) for v in self._work.err_f)
        st = self.state
        if code == _k.NONFINITE:
            self._raise_non_finite(step, i)
        if code == _k.PAIR_OVERLAP:
            raise SimulationError(
                f"overlap {value:.4g} m between bodies {i} and {j} at step {step} "
                f"(t = {step * self.system.dt:.6g} s) exceeds the bound {bound:.4g} m "
                f"(max_overlap_ratio = {self.system.max_overlap_ratio} x the smaller radius); "
                f"positions ({st.x[i]:.6g}, {st.y[i]:.6g}) and ({st.x[j]:.6g}, {st.y[j]:.6g})",
                step=step, bodies=(i, j), value=value,
            )  # fmt: skip
        if code == _k.WALL_OVERLAP:
            names = ("x_lo", "x_hi", "y_lo", "y_hi")
            raise SimulationError(
                f"body {i} overlaps wall {names[j]} by {value:.4g} m at step {step} "
                f"(t = {step * self.system.dt:.6g} s), beyond the bound {bound:.4g} m "
                f"(max_overlap_ratio = {self.system.max_overlap_ratio} x its radius)",
                step=step, bodies=(i,), value=value,
            )  # fmt: skip
        raise RuntimeError(f"advance returned unknown code {code}")

    def _raise_non_finite(self, step: int, i: int) -> None:
        """The :class:`SimulationError` of body ``i`` found non-finite after step ``step``: its
        index and kind, each non-finite field with its value, and its whole state."""
        st = self.state
        fields = {"x": st.x[i], "y": st.y[i], "vx": st.vx[i], "vy": st.vy[i], "omega": st.omega[i]}
        bad = {name: float(v) for name, v in fields.items() if not math.isfinite(v)}
        # (none only if the state was written to after the kernel returned)
        field, value = next(iter(bad.items()), (None, math.nan))
        kinds = self.system.kind_names
        k = int(self.system.bodies.kind[i])
        kind = kinds[k] if 0 <= k < len(kinds) else f"kind {k}"
        which = ", ".join(f"{name} = {v!r}" for name, v in bad.items()) or "no field now"
        raise SimulationError(
            f"non-finite state at step {step} (t = {step * self.system.dt:.6g} s): body {i} "
            f"({kind}) has {which}; its state x = ({float(st.x[i])!r}, {float(st.y[i])!r}), "
            f"v = ({float(st.vx[i])!r}, {float(st.vy[i])!r}), omega = {float(st.omega[i])!r}",
            step=step, bodies=(i,), value=value, field=field,
        )  # fmt: skip

    def stats(self) -> StepStats:
        """Contact, sliding and hold counts of the last step; rebuilds since this object exists."""
        s = self._work.stats
        return StepStats(
            contacts=int(s[_k.N_CONTACTS]),
            sliding_contacts=int(s[_k.N_SLIDING]),
            held_bodies=int(s[_k.N_HELD]),
            neighbour_rebuilds=int(s[_k.N_REBUILDS]),
        )

    def driven_log(self) -> DrivenLog:
        """The intruder's per-step log since :meth:`reset_driven_log` (or since creation)."""
        d = self._work.driven_log
        return DrivenLog(
            steps=int(d[_k.DL_STEPS]),
            held_steps=int(d[_k.DL_HELD_STEPS]),
            first_fast_step=int(d[_k.DL_FIRST_FAST]) - 1,
            max_speed=float(d[_k.DL_MAX_SPEED]),
        )

    def reset_driven_log(self) -> None:
        """Start the intruder's per-step log (:meth:`driven_log`) afresh."""
        self._work.driven_log[:] = 0.0

    # ------------------------------------------------------------------ energy
    def kinetic_energy(self) -> tuple[float, float]:
        b, st = self.system.bodies, self.state
        return kinetic_energy(st.vx, st.vy, st.omega, b.mass, b.inertia, b.fixed)

    def elastic_energy(self) -> tuple[float, float]:
        """(normal, tangential) spring energy over the current neighbour list and walls."""
        b, st, c = self.system.bodies, self.state, self.system.contacts
        if st.counters[1]:
            # The list is stale (never built): build it with a zero-step run so that every
            # contact is seen. This changes no positions or velocities.
            self._build_list_only()
        return elastic_energy(
            st.x, st.y, b.radius, b.height, b.kind, st.nbr_start, st.nbr_j, st.nbr_xi,
            c.pair_Ec, c.pair_g, self.system.box is not None, self.box_array, st.wall_xi,
            c.wall_Ec, c.wall_g,
        )  # fmt: skip

    def _build_list_only(self) -> None:
        st = self.state
        bodies = BodyArrays.of(self.system.bodies)
        params = self.parameters()
        while True:
            n_pairs = rebuild_neighbour_list(StateArrays.of(st), bodies, params, self._work)
            if n_pairs >= 0:
                break
            self._grow_list(-n_pairs)
        st.counters[1] = 0

    def mechanical_energy(self) -> float:
        return float(sum(self.kinetic_energy()) + sum(self.elastic_energy()))

    def energy(self) -> EnergyReport:
        """Energies now and the ledger since the start (or the last :meth:`reset_ledger`)."""
        e_t, e_r = self.kinetic_energy()
        e_n, e_s = self.elastic_energy()
        L = self.state.ledger
        return EnergyReport(
            kinetic=e_t,
            kinetic_rotational=e_r,
            elastic_normal=e_n,
            elastic_tangential=e_s,
            drive_work=float(L[_k.DRIVE_WORK]),
            dissipated_basal=float(L[_k.BASAL]),
            dissipated_normal_damping=float(L[_k.NORMAL_DAMPING]),
            dissipated_tangential_damping=float(L[_k.TANGENTIAL_DAMPING]),
            dissipated_coulomb_slip=float(L[_k.COULOMB_SLIP]),
            initial_mechanical=self.state.initial_mechanical,
        )

    def reset_ledger(self) -> None:
        """Start the energy bookkeeping afresh from the current state."""
        self.state.ledger[:] = 0.0
        self.state.initial_mechanical = self.mechanical_energy()

    # ------------------------------------------------------------------ last step
    def last_contact_forces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(fx, fy, torque) on each body from its contacts (grains and walls) in the last step.

        Copies of the kernel's force buffers: drive, external forces and basal friction are not
        included. Zero before the first step.
        """
        w = self._work
        return w.fx.copy(), w.fy.copy(), w.tz.copy()

    def build_neighbour_list(self) -> None:
        """Rebuild the neighbour list from the current positions now (no step is taken).

        The kernel rebuilds it on its own whenever a body has moved half the skin; this is for
        inspecting the list (its pair order, its springs) at a given state.
        """
        self._build_list_only()

    # ------------------------------------------------------------------ copies
    def copy(self) -> Simulation:
        """An independent copy: the same System and State bits, sharing no array with ``self``.

        Continuing the copy reproduces continuing the original bit for bit. A deep copy keeps
        every attribute (workspace and last-step counters included) and any aliasing between
        them, so it stays exact whatever buffers the simulator holds.
        """
        return _copy.deepcopy(self)

    # ------------------------------------------------------------------ observables
    @property
    def intruder_position(self) -> tuple[float, float]:
        i = self.system.intruder
        return float(self.state.x[i]), float(self.state.y[i])

    @property
    def intruder_velocity(self) -> tuple[float, float]:
        i = self.system.intruder
        return float(self.state.vx[i]), float(self.state.vy[i])


__all__ = ["Simulation", "SimulationError", "State", "StepStats", "init_state"]
