"""Input writers and runners for the peer engines (LAMMPS, LIGGGHTS) on one of our packings.

``write_lammps_input(sim, directory, steps, warmup)`` and ``write_liggghts_input(...)`` write a
data file and an input script that reproduce a :class:`dem_core.Simulation`'s bodies (positions,
velocities, spins, radii, masses), box, contact coefficients, time step, neighbour skin and drive,
as closely as the engine's own models allow; ``run_engine`` runs one and reads the engine's own
"Loop time" of the timed run. What is the same and what differs is written out in
``benchmarks/throughput.py``'s docstring. The conventions used here were checked on the Debian
packages (LAMMPS 29 Sep 2021 Update 2, LIGGGHTS-PUBLIC 3.8.0) with one- and two-body force tests
(``tests/test_benchmark_inputs.py``):

LAMMPS (``atom_style sphere``, ``dimension 2``, ``pair_style granular``):
- ``read_data`` sets the mass from the density as rho * 4/3 pi r^3 even in 2D, so the data file
  holds rho' = m / (4/3 pi r^3) with our m = rho pi r^2 h.
- ``hertz/material E e nu`` mixes an explicit pair coefficient with itself, E* = E/(2(1-nu^2)),
  and ``fix wall/gran`` uses E/(2(1-nu)). With nu = 0 both give E/2, so every pair type and wall
  gets E = 2 E_c (our E_c), nu = 0: F_n = 4/3 E_c sqrt(R delta) delta, R = r_i r_j/(r_i + r_j)
  (wall: R = r_i). The tangential ``mindlin`` stiffness is given explicitly, 8 G_c (times the
  contact radius a = sqrt(R delta) inside LAMMPS), so no NULL/mixing convention enters.
- Damping ``tsuji`` (the normal "damping" argument is then the restitution coefficient), with the
  tangential damping ``x_gamma_t`` = 2 sqrt(G_c/E_c) times the normal one, our ratio.
- ``fix nve/sphere disc``: disks, I = m r^2 / 2 as ours; ``fix enforce2d``.

LIGGGHTS (``atom_style granular``, ``dimension 2``, ``pair_style gran model hertz tangential
history``):
- In 2D the density is mass per area, m = rho pi r^2, so the data file holds rho' = m / (pi r^2).
- Materials per atom type (grain, intruder, glass walls as type 3) with LIGGGHTS' own mixing, which
  is ours: 1/E* = sum (1 - nu^2)/E, 1/G* = sum 2(2 - nu)(1 + nu)/E. ``soft_particles yes`` (the
  grains' E is below 5e6 Pa) and ``hard_particles yes`` (steel and glass are above 1e9 Pa).
- Restitution and friction per type pair; LIGGGHTS' Hertz damping. Its ``nve/sphere`` has no disk
  option: I = 2/5 m r^2 (a sphere's).

The drive is ``fix addforce`` on the intruder with equal-style variables for |F0 cos theta| and
F0 sin theta, theta = theta_0 + omega (step - 1) dt, theta_0 the simulation's phase at export.
"""

from __future__ import annotations

import math
import re
import resource
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ENGINES = ("lammps", "liggghts")
EXECUTABLES = {"lammps": "lmp", "liggghts": "liggghts"}
WALL_TYPE_LIGGGHTS_OFFSET = 1  # LIGGGHTS walls are atom type n_kinds + 1

_LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_CPU_RE = re.compile(r"([0-9.]+)% CPU use with \d+ MPI tasks")  # LAMMPS only
_BUILDS_RE = re.compile(r"Neighbor list builds = (\d+)")
_CONTACTS_RE = re.compile(r"PEER_CONTACTS_PER_BODY\s+([0-9.eE+-]+|nan)")


# --------------------------------------------------------------------------------------------------
# What we export
# --------------------------------------------------------------------------------------------------


def _g(value) -> str:
    """Shortest text that reads back as the same float (Python's repr)."""
    return repr(float(value))


def restitution_from_beta(beta: float) -> float:
    """Inverse of dem_core.physics.contact.damping_beta: e = exp(pi beta / sqrt(1 - beta^2))."""
    if beta >= 0.0:
        return 1.0
    return float(math.exp(math.pi * beta / math.sqrt(1.0 - beta * beta)))


def _check_exportable(sim) -> None:
    s = sim.system
    if s.box is None:
        raise ValueError("peer inputs need a system with walls (System.box is None)")
    if np.any(s.bodies.fixed):
        raise ValueError("peer inputs do not support fixed bodies (Bodies.fixed)")


def _n_kinds(sim) -> int:
    return int(sim.system.contacts.pair_Ec.shape[0])


def _drive(sim):
    """(F0, omega, theta_0) of the drive at export, or None when there is no drive."""
    if sim.system.intruder < 0 or sim.drive_amplitude == 0.0:
        return None
    return sim.drive_amplitude, sim.drive_omega, float(sim.drive_phase())


def _z_half(sim) -> float:
    return float(max(0.01, 2.0 * sim.system.bodies.radius.max()))


def lammps_density(sim) -> np.ndarray:
    """Data-file densities for LAMMPS: m = rho' 4/3 pi r^3 (its read_data rule, also in 2D)."""
    b = sim.system.bodies
    return b.mass / (4.0 / 3.0 * math.pi * b.radius**3)


def liggghts_density(sim) -> np.ndarray:
    """Data-file densities for LIGGGHTS in 2D: m = rho' pi r^2 (mass per area)."""
    b = sim.system.bodies
    return b.mass / (math.pi * b.radius**2)


def write_data_file(sim, path: Path, density: np.ndarray, n_types: int, title: str) -> Path:
    """A LAMMPS-format data file (atom style sphere/granular) with velocities and spins."""
    s, st, b = sim.system, sim.state, sim.system.bodies
    x_lo, x_hi, y_lo, y_hi = s.box
    zh = _z_half(sim)
    lines = [
        f"{title}",
        "",
        f"{s.n} atoms",
        f"{n_types} atom types",
        "",
        f"{_g(x_lo)} {_g(x_hi)} xlo xhi",
        f"{_g(y_lo)} {_g(y_hi)} ylo yhi",
        f"{_g(-zh)} {_g(zh)} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    for i in range(s.n):
        lines.append(
            f"{i + 1} {int(b.kind[i]) + 1} {_g(2.0 * b.radius[i])} {_g(density[i])} "
            f"{_g(st.x[i])} {_g(st.y[i])} 0"
        )
    lines += ["", "Velocities", ""]
    for i in range(s.n):
        lines.append(f"{i + 1} {_g(st.vx[i])} {_g(st.vy[i])} 0 0 0 {_g(st.omega[i])}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _drive_commands(sim) -> list[str]:
    d = _drive(sim)
    if d is None:
        return ["# no drive (F0 = 0 or no intruder)"]
    F0, omega, theta0 = d
    dt = sim.system.dt
    return [
        "# the paper's drive on the intruder: F = |F0 cos theta| i + F0 sin theta j",
        f"group intruder id {sim.system.intruder + 1}",
        f"variable F0 equal {_g(F0)}",
        f"variable omega equal {_g(omega)}",
        f"variable theta equal {_g(theta0)}+v_omega*(step-1)*{_g(dt)}",
        "variable drive_x equal abs(v_F0*cos(v_theta))",
        "variable drive_y equal v_F0*sin(v_theta)",
        "fix drive intruder addforce v_drive_x v_drive_y 0.0",
    ]


PHASES = ("both", "warmup", "timed")
RESTART_FILE = "warm.restart"  # written by the "warmup" input, read by the "timed" one


def input_name(engine: str, phase: str) -> str:
    """``in.<engine>`` for the one-file input, ``in.<engine>.warmup`` / ``.timed`` for the pair."""
    if phase not in PHASES:
        raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
    return f"in.{engine}" if phase == "both" else f"in.{engine}.{phase}"


def _contact_count_commands() -> list[str]:
    # contacts per body at the end, measured outside the timed run
    return [
        "compute contacts all contact/atom",
        "compute contacts_sum all reduce sum c_contacts",
        "thermo_style custom step atoms c_contacts_sum",
        "thermo_modify norm no",
        "run 0",
        "variable cpb equal c_contacts_sum/atoms",
        'print "PEER_CONTACTS_PER_BODY ${cpb}"',
    ]


def _run_commands(
    steps: int, warmup: int, dump_every: int | None, engine: str, phase: str = "both"
) -> list[str]:
    """The run section. ``both``: warm-up, timed run, contact count (one engine process per
    measurement). ``warmup``: the warm-up, then ``write_restart`` (once per engine).
    ``timed``: the timed run from that restart (one process per round), no warm-up to repeat."""
    out = [
        "thermo_style custom step atoms ke",
        "thermo_modify norm no",
        f"thermo {max(warmup, steps, 1)}",
    ]
    if dump_every is not None:
        fmt = '"%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g"'
        out += [
            f"dump forces all custom {dump_every} dump.{engine} "
            "id type mass radius x y vx vy fx fy omegaz tqz",
            f"dump_modify forces sort id format {'line ' if engine == 'lammps' else ''}{fmt}",
        ]
    if phase in ("both", "warmup"):
        out += ['print "PEER_PHASE warmup"', f"run {warmup}"]
    if phase == "warmup":
        out.append(f"write_restart {RESTART_FILE}")
    if phase in ("both", "timed"):
        out += ['print "PEER_PHASE timed"', f"run {steps}"]
    return out + _contact_count_commands()


# --------------------------------------------------------------------------------------------------
# LAMMPS
# --------------------------------------------------------------------------------------------------


def lammps_pair_coefficients(sim) -> dict[tuple[int, int], dict[str, float]]:
    """Per type pair (1-based): E (= 2 E_c, with nu = 0), restitution, k_t (8 G_c), x_gamma, mu."""
    c = sim.system.contacts
    k = _n_kinds(sim)
    out = {}
    for a in range(k):
        for b in range(a, k):
            Ec, g = float(c.pair_Ec[a, b]), float(c.pair_g[a, b])
            out[(a + 1, b + 1)] = {
                "E": 2.0 * Ec,
                "restitution": restitution_from_beta(float(c.pair_beta[a, b])),
                "kt": 8.0 * g * Ec,
                "x_gamma_t": 2.0 * math.sqrt(g),
                "mu": float(c.pair_mu[a, b]),
            }
    return out


def lammps_wall_coefficients(sim) -> dict[int, dict[str, float]]:
    """Per type (1-based), against the lateral walls; same convention as the pairs."""
    c = sim.system.contacts
    out = {}
    for a in range(_n_kinds(sim)):
        Ec, g = float(c.wall_Ec[a]), float(c.wall_g[a])
        out[a + 1] = {
            "E": 2.0 * Ec,
            "restitution": restitution_from_beta(float(c.wall_beta[a])),
            "kt": 8.0 * g * Ec,
            "x_gamma_t": 2.0 * math.sqrt(g),
            "mu": float(c.wall_mu[a]),
        }
    return out


def _lammps_model(p: dict[str, float]) -> str:
    return (
        f"hertz/material {_g(p['E'])} {_g(p['restitution'])} 0.0 "
        f"tangential mindlin {_g(p['kt'])} {_g(p['x_gamma_t'])} {_g(p['mu'])} "
        "damping tsuji"
    )


def write_lammps_input(
    sim,
    directory,
    steps: int,
    warmup: int,
    *,
    neighbor: str = "bin",
    dump_every: int | None = None,
    config=None,
    phase: str = "both",
) -> Path:
    """Write ``data.lammps`` and ``in.lammps`` into ``directory``; returns the input's path.

    Everything comes from ``sim`` (its contact tables); ``config`` is accepted for symmetry with
    :func:`write_liggghts_input` and unused. ``phase`` (see :func:`_run_commands`): ``"warmup"``
    writes ``in.lammps.warmup`` (read_data, warm-up, write_restart), ``"timed"`` writes
    ``in.lammps.timed`` (read_restart, the same settings, the timed run) and no data file.
    """
    _check_exportable(sim)
    name = input_name("lammps", phase)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    s = sim.system
    k = _n_kinds(sim)
    x_lo, x_hi, y_lo, y_hi = s.box
    lines = ["# written by benchmarks/peers.py from an undulate (dem_core) packing"]
    if phase == "timed":
        # The restart holds units, dimension, atom style, boundary, the atoms, the time step
        # counter and the contact histories (pair and wall/gran); fixes, neighbour settings and
        # communication options are not stored, so they are given again below, with the same
        # fix IDs so that the walls' per-atom history is picked up again.
        lines += [f"read_restart {RESTART_FILE}", "comm_modify vel yes"]
    else:
        write_data_file(
            sim, directory / "data.lammps", lammps_density(sim), k, "undulate -> LAMMPS"
        )
        lines += [
            "units si",
            "dimension 2",
            "atom_style sphere",
            "boundary f f p",
            "comm_modify vel yes",
            "read_data data.lammps",
        ]
    lines += [
        f"neighbor {_g(s.skin)} {neighbor}",
        "neigh_modify delay 0 every 1 check yes",
        "pair_style granular",
    ]
    for (a, b), p in lammps_pair_coefficients(sim).items():
        lines.append(f"pair_coeff {a} {b} {_lammps_model(p)}")
    kinds_present = sorted({int(v) + 1 for v in s.bodies.kind})
    for t, p in lammps_wall_coefficients(sim).items():
        if t not in kinds_present:
            continue
        lines.append(f"group kind{t} type {t}")
        lines.append(
            f"fix wallx{t} kind{t} wall/gran granular {_lammps_model(p)} "
            f"xplane {_g(x_lo)} {_g(x_hi)}"
        )
        lines.append(
            f"fix wally{t} kind{t} wall/gran granular {_lammps_model(p)} "
            f"yplane {_g(y_lo)} {_g(y_hi)}"
        )
    lines += [
        "fix integrate all nve/sphere disc",
        "fix plane all enforce2d",
        f"timestep {_g(s.dt)}",
    ]
    lines += _drive_commands(sim)
    lines += _run_commands(steps, warmup, dump_every, "lammps", phase)
    path = directory / name
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------------------------------
# LIGGGHTS
# --------------------------------------------------------------------------------------------------


def liggghts_materials(config) -> tuple[list[float], list[float]]:
    """(E, nu) per LIGGGHTS type: grain, intruder, wall (glass), from the configuration."""
    mats = [
        config.materials[config.grains.material],
        config.materials[config.intruder.material],
        config.materials[config.box.wall_material],
    ]
    return [m.youngs_modulus for m in mats], [m.poisson_ratio for m in mats]


def _config_of(sim, config):
    from dem_core import load_config
    from dem_core.configuration.config import SimulationConfig

    if isinstance(config, SimulationConfig):
        return config
    if config is not None:
        return load_config(config)
    name = sim.system.metadata.get("config")
    if name is None:
        raise ValueError("LIGGGHTS input: pass config= (System.metadata has no 'config')")
    return load_config(name)


def _check_liggghts_mixing(sim, E, nu) -> None:
    """LIGGGHTS mixes per-type materials; make sure that reproduces our contact tables."""
    from dem_core.physics.contact import effective_modulus, effective_shear_modulus

    c = sim.system.contacts
    k = _n_kinds(sim)
    w = k  # wall type index (0-based)
    checks = []
    for a in range(k):
        for b in range(k):
            checks.append((c.pair_Ec[a, b], effective_modulus(E[a], nu[a], E[b], nu[b])))
            Gc = effective_shear_modulus(E[a], nu[a], E[b], nu[b])
            checks.append((c.pair_g[a, b] * c.pair_Ec[a, b], Gc))
        checks.append((c.wall_Ec[a], effective_modulus(E[a], nu[a], E[w], nu[w])))
    for ours, theirs in checks:
        if not math.isclose(float(ours), float(theirs), rel_tol=1e-9):
            raise ValueError(
                f"LIGGGHTS materials do not reproduce the contact table ({ours} vs {theirs}); "
                "the system's contact tables were not built from this configuration"
            )


def _type_pair_matrix(sim, pair_values, wall_values) -> list[float]:
    """Row-major (k+1) x (k+1) matrix over types grain, intruder, wall."""
    k = _n_kinds(sim)
    m = np.zeros((k + 1, k + 1))
    m[:k, :k] = pair_values
    m[:k, k] = wall_values
    m[k, :k] = wall_values
    m[k, k] = wall_values[0]  # wall-wall: never used
    return [float(v) for v in m.ravel()]


def write_liggghts_input(
    sim,
    directory,
    steps: int,
    warmup: int,
    *,
    config=None,
    dump_every: int | None = None,
    phase: str = "both",
) -> Path:
    """Write ``data.liggghts`` and ``in.liggghts`` into ``directory``; returns the input's path.

    ``config`` (a SimulationConfig, preset name or path) supplies the materials; by default the
    preset named in ``sim.system.metadata['config']``. ``phase`` as in
    :func:`write_lammps_input` (``in.liggghts.warmup`` / ``in.liggghts.timed``).
    """
    _check_exportable(sim)
    name = input_name("liggghts", phase)
    cfg = _config_of(sim, config)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    s, c = sim.system, sim.system.contacts
    k = _n_kinds(sim)
    if k != 2:
        raise ValueError(f"LIGGGHTS input: expected 2 body kinds (grain, intruder), got {k}")
    E, nu = liggghts_materials(cfg)
    _check_liggghts_mixing(sim, E, nu)
    n_types = k + WALL_TYPE_LIGGGHTS_OFFSET
    if phase != "timed":
        write_data_file(
            sim, directory / "data.liggghts", liggghts_density(sim), n_types,
            "undulate -> LIGGGHTS",
        )  # fmt: skip
    e_pair = np.vectorize(restitution_from_beta)(c.pair_beta)
    e_wall = np.vectorize(restitution_from_beta)(c.wall_beta)
    rest = _type_pair_matrix(sim, e_pair, e_wall)
    fric = _type_pair_matrix(sim, c.pair_mu, c.wall_mu)
    x_lo, x_hi, y_lo, y_hi = s.box
    wall = "wall/gran model hertz tangential history primitive type 3"

    def fmt(values):
        return " ".join(_g(v) for v in values)

    lines = ["# written by benchmarks/peers.py from an undulate (dem_core) packing"]
    if phase == "timed":
        # As for LAMMPS: the restart holds the atoms, the step counter and the per-atom contact
        # histories; the materials (fix property/global), pair style, walls and integrator are
        # given again with the same IDs.
        lines += [
            "soft_particles yes",
            "hard_particles yes",
            f"read_restart {RESTART_FILE}",
            "newton off",  # not restored from the restart; its pair gran insists on it
            "communicate single vel yes",
        ]
    else:
        lines += [
            "units si",
            "dimension 2",
            "atom_style granular",
            "boundary f f p",
            "newton off",
            "communicate single vel yes",
            "soft_particles yes",
            "hard_particles yes",
            "read_data data.liggghts",
        ]
    lines += [
        f"neighbor {_g(s.skin)} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"fix m1 all property/global youngsModulus peratomtype {fmt(E)}",
        f"fix m2 all property/global poissonsRatio peratomtype {fmt(nu)}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair {n_types} {fmt(rest)}",
        f"fix m4 all property/global coefficientFriction peratomtypepair {n_types} {fmt(fric)}",
        "pair_style gran model hertz tangential history",
        "pair_coeff * *",
        f"timestep {_g(s.dt)}",
        f"fix wall_xlo all {wall} xplane {_g(x_lo)}",
        f"fix wall_xhi all {wall} xplane {_g(x_hi)}",
        f"fix wall_ylo all {wall} yplane {_g(y_lo)}",
        f"fix wall_yhi all {wall} yplane {_g(y_hi)}",
        "fix integrate all nve/sphere",
        "fix plane all enforce2d",
    ]
    lines += _drive_commands(sim)
    lines += _run_commands(steps, warmup, dump_every, "liggghts", phase)
    path = directory / name
    path.write_text("\n".join(lines) + "\n")
    return path


WRITERS = {"lammps": write_lammps_input, "liggghts": write_liggghts_input}


# --------------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------------


@dataclass
class PeerRun:
    engine: str
    procs: int
    command: str
    ok: bool
    error: str | None = None
    loop_time_s: float | None = None
    steps: int | None = None
    atoms: int | None = None
    particle_steps_per_s: float | None = None
    contacts_per_body: float | None = None
    neighbor_builds: int | None = None  # during the timed run
    cpu_use_percent: float | None = None  # LAMMPS's own "% CPU use" of the timed run
    wall_s: float | None = None  # the whole engine process (start-up included)
    # user + system CPU time of the engine process and everything it waited for (mpirun's
    # ranks), from getrusage(RUSAGE_CHILDREN) around it: the whole process, start-up included
    cpu_s: float | None = None
    output_tail: str = field(default="", repr=False)


def find_executable(engine: str) -> str | None:
    return shutil.which(EXECUTABLES[engine])


def find_mpirun() -> str | None:
    return shutil.which("mpirun")


def engine_version(engine: str) -> str | None:
    """The engine's own version banner, or None if not installed."""
    exe = find_executable(engine)
    if exe is None:
        return None
    try:
        if engine == "lammps":
            out = subprocess.run([exe, "-h"], capture_output=True, text=True, timeout=30).stdout
            m = re.search(r"Large-scale Atomic/Molecular Massively Parallel Simulator - (.+)", out)
            return f"LAMMPS {m.group(1).strip()}" if m else None
        out = subprocess.run(
            [exe, "-in", "/dev/null", "-log", "none"], capture_output=True, text=True, timeout=30
        ).stdout
        m = re.search(r"LIGGGHTS \(Version ([^,)]+)", out)
        return m.group(1).strip() if m else None
    except (OSError, subprocess.SubprocessError):
        return None


def mpirun_version() -> str | None:
    exe = find_mpirun()
    if exe is None:
        return None
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    first = (out.stdout or out.stderr).strip().splitlines()
    return first[0] if first else None


def engine_command(
    engine: str, input_name: str, procs: int, mpirun_args: tuple[str, ...] = ()
) -> list[str] | None:
    exe = find_executable(engine)
    if exe is None:
        return None
    # in.lammps -> log.lammps.1p, in.lammps.timed -> log.lammps.timed.1p: one log per input
    log_name = "log." + input_name.removeprefix("in.") + f".{procs}p"
    cmd = [exe, "-in", input_name, "-log", log_name]
    if procs == 1:
        return cmd
    mpirun = find_mpirun()
    if mpirun is None:
        return None
    return [mpirun, "--allow-run-as-root", "-np", str(procs), *mpirun_args, *cmd]


def parse_output(text: str) -> tuple[list[tuple[float, int, int, int]], float | None]:
    """All (loop time, procs, steps, atoms) records and the contacts per body printed."""
    loops = [(float(t), int(p), int(s), int(a)) for t, p, s, a in _LOOP_RE.findall(text)]
    m = _CONTACTS_RE.findall(text)
    cpb = float(m[-1]) if m and m[-1] != "nan" else None
    return loops, cpb


def run_engine(
    engine: str,
    input_path,
    procs: int = 1,
    steps: int | None = None,
    timeout: float = 3600.0,
    mpirun_args: tuple[str, ...] = (),
    phase: str = "both",
) -> PeerRun:
    """Run an input written by the writers above, in its directory; never raises on failure.

    ``procs`` > 1 runs ``mpirun --allow-run-as-root -np procs [mpirun_args] exe ...``. ``phase``
    is the writer's: which "Loop time" record is the measured run (``both``: the second, after
    the warm-up; ``warmup``: the warm-up's; ``timed``: the first).
    """
    measured = 1 if phase == "both" else 0
    input_path = Path(input_path)
    cmd = engine_command(engine, input_path.name, procs, tuple(mpirun_args))
    if cmd is None:
        why = "mpirun not found" if procs > 1 and find_executable(engine) else "not installed"
        return PeerRun(engine, procs, "", False, error=f"{EXECUTABLES[engine]}: {why}")
    command = " ".join(cmd)
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, cwd=input_path.parent, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired as exc:
        tail = (exc.stdout or b"")[-2000:]
        tail = tail.decode(errors="replace") if isinstance(tail, bytes) else tail
        return PeerRun(engine, procs, command, False, error=f"timed out after {timeout:.0f} s",
                       output_tail=tail)  # fmt: skip
    except OSError as exc:
        return PeerRun(engine, procs, command, False, error=f"could not start: {exc}")
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    text = proc.stdout + "\n" + proc.stderr
    tail = text[-3000:]
    loops, cpb = parse_output(text)
    errors = [ln for ln in text.splitlines() if "ERROR" in ln]
    if proc.returncode != 0 or errors:
        msg = errors[0].strip() if errors else f"exit status {proc.returncode}"
        return PeerRun(engine, procs, command, False, error=msg, wall_s=wall, output_tail=tail)
    # The records are: [warm-up,] timed run, the 0-step contact count.
    if len(loops) < measured + 1:
        return PeerRun(engine, procs, command, False, error="no 'Loop time' of the timed run",
                       wall_s=wall, cpu_s=cpu_s, output_tail=tail)  # fmt: skip
    loop, p, n_steps, atoms = loops[measured]
    if steps is not None and n_steps != steps:
        return PeerRun(engine, procs, command, False,
                       error=f"timed run reports {n_steps} steps, expected {steps}",
                       wall_s=wall, output_tail=tail)  # fmt: skip
    rate = atoms * n_steps / loop if loop > 0 else None
    builds = _BUILDS_RE.findall(text)
    cpu = _CPU_RE.findall(text)
    return PeerRun(
        engine, procs, command, True, loop_time_s=loop, steps=n_steps, atoms=atoms,
        particle_steps_per_s=rate, contacts_per_body=cpb,
        neighbor_builds=int(builds[measured]) if len(builds) > measured else None,
        cpu_use_percent=float(cpu[measured]) if len(cpu) > measured else None, wall_s=wall,
        cpu_s=cpu_s, output_tail=tail,
    )  # fmt: skip


def read_dump(path) -> dict[str, np.ndarray]:
    """Columns of the last frame of a ``dump custom`` file written with ``dump_every``."""
    lines = Path(path).read_text().splitlines()
    starts = [i for i, ln in enumerate(lines) if ln.startswith("ITEM: TIMESTEP")]
    frame = lines[starts[-1] :]
    n = int(frame[3])
    head = next(i for i, ln in enumerate(frame) if ln.startswith("ITEM: ATOMS"))
    names = frame[head].split()[2:]
    rows = np.array([[float(v) for v in ln.split()] for ln in frame[head + 1 : head + 1 + n]])
    return {name: rows[:, j] for j, name in enumerate(names)}
