"""Throughput of the DEM core, and of the peer engines on the same packing (README, performance).

    python benchmarks/throughput.py                      # the paper's system, peers if installed
    python benchmarks/throughput.py --preset small       # quick run on the reduced domain
    python benchmarks/throughput.py --no-peers --steps 5000 --warmup 5000
    python benchmarks/throughput.py --peers-only --keep-inputs peer_inputs/

What is measured (particle-steps per second = bodies x steps / wall time, compile excluded):

1. The packing: ``prepare_packing(preset, packing_fraction, seed)`` (timed: ``preparation_s``), and
   ``dem_core.cache.cached_packing`` if that module exists (``preparation_cached_s``: a cache hit).
   Paper preset: phi = 0.807, 8416 bodies (5131 small + 3284 large grains + the intruder).
2. Ours: the intruder driven by the paper's force, F0 = 0.8 N, omega = 100 rad/s, phase 0 at the
   start; ``--warmup`` steps (default 20,000: they also compile), then three copies of the
   warmed-up, driven, contacting state (``copy.deepcopy``) are each advanced ``--steps`` steps
   (default 20,000): one strip on one thread (``ours_1t``, ``Simulation.strips = 1``: the serial
   run), eight strips on one thread (``ours_strips_1t``: the cost of the decomposition)
   and on all threads (``ours_all``, ``numba.config.NUMBA_NUM_THREADS``); the last two must end in
   the same state bit for bit (``all_threads_same_state``). The threading layer and
   ``OMP_WAIT_POLICY`` are recorded (default: unset; ``active`` would keep the OpenMP team spinning
   after our runs and steal a core from the peers). All of our physics is on: basal friction,
   the energy ledger, the overlap/NaN guards.
   With ``--repeat R`` each variant (ours and the peers') is timed R times from the same start and
   the best is reported (all runs are in the JSON): the machine may be shared.
3. JIT start-up: ``import dem_core`` + a first tiny run in a subprocess with a fresh, empty
   ``NUMBA_CACHE_DIR`` (``jit_cold_s``), then the same command again with that cache now warm
   (``jit_cached_s``).
4. Peers (each if installed: Debian packages ``lammps`` -> ``lmp``, ``liggghts``; 2 processes
   with ``mpirun --allow-run-as-root -np 2``): an equivalent input written by
   ``benchmarks/peers.py`` from the same prepared packing at rest, the same warm-up and timed step
   counts from the same start (drive on from step 0), timed by the engine's own "Loop time" of
   the timed run. They run in a temporary directory (``--keep-inputs DIR`` keeps a copy).

The last line printed is one JSON object; a Markdown table for the README comes before it.

Same in our model and in the peers' inputs:
- the bodies (positions, radii, masses: the data-file densities are converted so that each
  engine's own mass rule gives our m = rho pi r^2 h), two body types (grain, intruder), the box
  with four frictional walls, the time step (3.2e-6 s), the neighbour skin (0.5 mm, checked every
  step), the drive (fix addforce of |F0 cos wt| i + F0 sin wt j on the intruder, same phase);
- the contact moduli E_c and G_c of every pair type and of the walls (Table I materials), the
  restitution and Coulomb friction of every pair type (Table II), normal + tangential contact
  forces with a tangential history spring and a Coulomb cap, 2D (disks moving in the plane,
  ``dimension 2`` + ``fix enforce2d``).

Different (so the peers' figure is an honest throughput reference for the same number of bodies,
a similar number of contacts and the same time step, not the same physics):
- normal law: ours is Herman's law for disks of finite height (a secant stiffness
  k_n = pi E_c h_m f(delta r_c / 2 h_m^2), nearly linear in the overlap); the peers use Hertz for
  spheres, F = 4/3 E_c sqrt(R delta) delta, softer at these overlaps, so the overlaps and contact
  counts differ somewhat (both are printed);
- tangential stiffness: ours 6 (G_c/E_c) k_n, a scalar spring along the contact tangent; the peers
  Mindlin 8 G_c sqrt(R delta) with a 3-vector spring;
- damping: ours gamma_n = -beta sqrt(5 k_n m*) (LIGGGHTS' form, on Herman's k_n), gamma_t =
  2 sqrt(G_c/E_c) gamma_n; LAMMPS Tsuji's alpha(e) sqrt(m* k_n) with the same tangential ratio;
  LIGGGHTS its own Hertz damping 2 sqrt(5/6) beta sqrt(S_n m*). They differ slightly;
- basal friction (static/dynamic Coulomb friction on the plate with the speed threshold v') is
  absent in the peers: neither engine has it natively, so the peers' grains slide freely on the
  base (the notes measured LAMMPS with per-atom-variable basal friction at about half its speed);
- our kernel also books the energy ledger every step and checks every body for NaN and every
  contact against the overlap bound; the peers do neither;
- integrator: ours semi-implicit Euler, the peers velocity Verlet; moment of inertia: ours and
  LAMMPS (``nve/sphere disc``) m r^2 / 2, LIGGGHTS a sphere's 2/5 m r^2;
- contacts per body: ours (``contacts_per_body``) counts disk-disk and disk-wall contacts,
  2 (pairs + walls) / n; ``contacts_per_body_pairs`` and the peers' (``compute contact/atom``)
  count disk-disk contacts only, 2 pairs / n.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numba  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks import peers  # noqa: E402

F0, OMEGA = 0.8, 100.0  # the paper's forcing (Eq. 3)
PARALLEL_STRIPS = 8  # index strips of the threaded runs (Simulation.strips)

JIT_PROBE = textwrap.dedent(
    """
    import time
    t0 = time.perf_counter()
    import numpy as np
    import dem_core
    cfg = dem_core.load_config("small")
    system = dem_core.system_from_config(
        cfg, np.array([0.008, 0.002, 0.0025]),
        np.array([dem_core.INTRUDER, dem_core.GRAIN, dem_core.GRAIN]))
    sim = dem_core.Simulation(system, [-0.02, 0.0, 0.0046], [0.0, 0.0, 0.0])
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)
    sim.run(100)
    print("JIT_PROBE_S", time.perf_counter() - t0)
    """
)


def dem_core_revision() -> str | None:
    """``<HEAD commit>`` of the repository, ``+dirty`` if dem_core/ differs from it (read-only)."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
            timeout=30,
        )  # fmt: skip
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "dem_core"], cwd=ROOT, capture_output=True,
            text=True, timeout=30,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def log(msg: str) -> None:
    print(msg, flush=True)


def load_average() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


# ------------------------------------------------------------------------------------ preparation


def prepare(cfg, packing_fraction, seed):
    """(simulation, preparation_s, cached info dict)."""
    from dem_core.packing import prepare_packing

    t0 = time.perf_counter()
    sim = prepare_packing(cfg, packing_fraction, seed)
    prep = time.perf_counter() - t0
    log(f"packing: {sim.system.n} bodies prepared in {prep:.1f} s (prepare_packing, cold)")
    cached = {"preparation_cached_s": None, "preparation_cache_first_call_s": None, "cache": None}
    try:
        from dem_core.cache import cached_packing
    except ImportError:
        cached["cache"] = "dem_core.cache not present"
        log("packing cache: dem_core.cache not present, skipped")
        return sim, prep, cached
    try:
        t0 = time.perf_counter()
        cached_packing(cfg, packing_fraction, seed)  # fills the cache if it was empty
        fill = time.perf_counter() - t0
        t0 = time.perf_counter()
        hit = cached_packing(cfg, packing_fraction, seed)
        cached_s = time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - a broken cache must not stop the benchmark
        cached["cache"] = f"cached_packing failed: {type(exc).__name__}: {exc}"
        log(f"packing cache: {cached['cache']}")
        return sim, prep, cached
    same = bool(
        np.array_equal(hit.state.x, sim.state.x) and np.array_equal(hit.state.y, sim.state.y)
    )
    cached.update(
        preparation_cached_s=cached_s,
        preparation_cache_first_call_s=fill,
        cache="ok" if same else "ok, but the cached packing differs from prepare_packing's",
    )
    log(f"packing cache: first call {fill:.2f} s, hit {cached_s:.3f} s ({cached['cache']})")
    return sim, prep, cached


# ------------------------------------------------------------------------------------------- ours


def pair_contacts(sim) -> int:
    """Disk-disk contacts (overlap > 0) in the current neighbour list."""
    st, r = sim.state, sim.system.bodies.radius
    n_pairs = st.n_pairs
    i = np.repeat(np.arange(sim.system.n), np.diff(st.nbr_start))[:n_pairs]
    j = st.nbr_j[:n_pairs]
    d2 = (st.x[i] - st.x[j]) ** 2 + (st.y[i] - st.y[j]) ** 2
    return int(np.count_nonzero(d2 < (r[i] + r[j]) ** 2))


def time_ours(sim, steps: int, warmup: int, repeat: int = 1) -> dict:
    n = sim.system.n
    all_threads = int(numba.config.NUMBA_NUM_THREADS)
    t0 = time.perf_counter()
    sim.run(warmup)
    warm_s = time.perf_counter() - t0
    log(f"ours: warm-up {warmup} steps (compile included) in {warm_s:.1f} s")
    # Exercise each thread setting once on a throwaway copy, so that nothing the kernel might
    # compile or allocate per thread count lands in the timed runs.
    strips_all = PARALLEL_STRIPS if all_threads > 1 else 1
    variants = (("1t", 1, 1), ("strips_1t", 1, strips_all), ("all", all_threads, strips_all))
    primer = copy.deepcopy(sim)
    for _, threads, strips in variants:
        numba.set_num_threads(threads)
        primer.strips = strips
        primer.run(min(200, max(steps, 1)))
    del primer
    out: dict = {"threads_all": all_threads, "strips_all": strips_all, "warmup_s": warm_s,
                 "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
                 "threading_layer": None}  # fmt: skip
    finals = {}
    for label, threads, strips in variants:
        rates, loads = [], []
        for _ in range(repeat):
            run = copy.deepcopy(sim)  # every timed run starts from the same warmed-up state
            run.strips = strips
            numba.set_num_threads(threads)
            rebuilds0 = run.stats().neighbour_rebuilds
            loads.append(load_average())
            t0 = time.perf_counter()
            run.run(steps)
            wall = time.perf_counter() - t0
            rates.append(n * steps / wall)
            stats = run.stats()
            rebuilds = stats.neighbour_rebuilds - rebuilds0
            log(
                f"ours, {threads} thread(s), {strips} strip(s): {steps} steps in {wall:.2f} s = "
                f"{rates[-1]:.4g} "
                f"particle-steps/s ({1e9 / rates[-1]:.0f} ns), {stats.contacts} contacts, "
                f"{stats.held_bodies} held, {rebuilds} neighbour rebuilds (load {loads[-1]})"
            )
        out[f"ours_{label}"] = max(rates)
        out[f"ours_{label}_runs"] = rates
        out[f"load_avg_before_ours_{label}"] = loads
        out["ours_neighbour_rebuilds_timed"] = rebuilds
        finals[label] = run
    numba.set_num_threads(all_threads)
    if all_threads > 1:
        out["threading_layer"] = numba.threading_layer()
    a, b = finals["strips_1t"], finals["all"]
    out["contacts_per_body"] = 2.0 * a.stats().contacts / n
    out["contacts_per_body_pairs"] = 2.0 * pair_contacts(a) / n
    out["held_fraction"] = a.stats().held_bodies / n
    out["all_threads_same_state"] = bool(
        np.array_equal(a.state.x, b.state.x) and np.array_equal(a.state.vx, b.state.vx)
    )
    out["intruder_x_after"] = a.intruder_position[0]
    return out


# -------------------------------------------------------------------------------------------- JIT


def jit_startup() -> dict:
    """Import + first tiny run, in a subprocess, with a fresh cache directory and then warm."""
    cache_dir = tempfile.mkdtemp(prefix="undulate-numba-cache-")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out: dict = {"jit_cold_s": None, "jit_cached_s": None}
    try:
        for key in ("jit_cold_s", "jit_cached_s"):
            t0 = time.perf_counter()
            proc = subprocess.run(
                [sys.executable, "-c", JIT_PROBE],
                env=env, cwd=ROOT, capture_output=True, text=True, timeout=1800,
            )  # fmt: skip
            wall = time.perf_counter() - t0
            line = [ln for ln in proc.stdout.splitlines() if ln.startswith("JIT_PROBE_S")]
            if proc.returncode != 0 or not line:
                out[key + "_error"] = (proc.stderr or proc.stdout)[-500:]
                log(f"JIT probe ({key}) failed:\n{out[key + '_error']}")
                break
            out[key] = float(line[-1].split()[1])
            out[key.replace("_s", "_process_s")] = wall
            log(f"JIT start-up ({key[4:-2]}): import + first run {out[key]:.2f} s "
                f"(whole process {wall:.2f} s)")  # fmt: skip
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)
    return out


# ------------------------------------------------------------------------------------------ peers


def run_peers(
    sim, cfg, steps: int, warmup: int, keep: str | None, repeat: int = 1, mpirun_args=()
) -> dict:
    out: dict = {"peer_errors": {}, "peer_commands": {}, "versions": {}}
    work = Path(tempfile.mkdtemp(prefix="undulate-peers-"))
    try:
        out["versions"]["mpirun"] = peers.mpirun_version()
        for engine in peers.ENGINES:
            version = peers.engine_version(engine)
            out["versions"][engine] = version
            for procs in (1, 2):
                key = f"{engine}_1t" if procs == 1 else f"{engine}_{procs}p"
                out[key] = None
                out[f"{key}_contacts_per_body"] = None
                if peers.find_executable(engine) is None:
                    out["peer_errors"][key] = f"{peers.EXECUTABLES[engine]} not installed"
                    log(f"{engine}, {procs} process(es): skipped ({out['peer_errors'][key]})")
                    continue
                d = work / f"{engine}_{procs}p"
                try:
                    path = peers.WRITERS[engine](sim, d, steps, warmup, config=cfg)
                except Exception as exc:  # noqa: BLE001 - report, go on with the others
                    out["peer_errors"][key] = f"input writer failed: {type(exc).__name__}: {exc}"
                    log(f"{engine}: {out['peer_errors'][key]}")
                    continue
                runs = []
                for _ in range(repeat):
                    load = load_average()
                    res = peers.run_engine(
                        engine, path, procs=procs, steps=steps, timeout=3600,
                        mpirun_args=mpirun_args,
                    )  # fmt: skip
                    out["peer_commands"][key] = f"cd {d.name} && {res.command}"
                    out.setdefault(f"load_avg_before_{key}", []).append(load)
                    if not res.ok:
                        out["peer_errors"][key] = res.error
                        log(f"{engine}, {procs} process(es): FAILED: {res.error}\n"
                            f"{res.output_tail[-1500:]}")  # fmt: skip
                        break
                    runs.append(res)
                    log(
                        f"{version}, {procs} process(es): {res.steps} steps x {res.atoms} atoms "
                        f"in {res.loop_time_s:.2f} s = {res.particle_steps_per_s:.4g} "
                        f"particle-steps/s, {res.contacts_per_body} contacts per body, "
                        f"{res.neighbor_builds} neighbour builds"
                        + (f", {res.cpu_use_percent}% CPU use" if res.cpu_use_percent else "")
                        + f" (load {load})"
                    )
                if not runs or key in out["peer_errors"]:
                    continue
                best = max(runs, key=lambda r: r.particle_steps_per_s)
                out[key] = best.particle_steps_per_s
                out[f"{key}_runs"] = [r.particle_steps_per_s for r in runs]
                out[f"{key}_contacts_per_body"] = best.contacts_per_body
                out[f"{key}_loop_time_s"] = best.loop_time_s
                out[f"{key}_neighbour_builds_timed"] = best.neighbor_builds
                out[f"{key}_cpu_use_percent"] = best.cpu_use_percent
    finally:
        if keep:
            dest = Path(keep)
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copytree(work, dest, dirs_exist_ok=True)
            log(f"peer inputs and logs kept in {dest}")
        shutil.rmtree(work, ignore_errors=True)
    return out


# ----------------------------------------------------------------------------------------- report


def _ratio(a, b):
    return a / b if a is not None and b else None


def _fmt(v, spec=".3g"):
    return "n/a" if v is None else format(v, spec)


def markdown_table(r: dict) -> str:
    head = (
        f"{r['n_bodies']} bodies ({r['preset']}, phi = {r['packing_fraction']}), dt = 3.2e-6 s, "
        f"{r['warmup']} warm-up + {r['steps']} timed steps, driven F0 = {F0} N, "
        f"omega = {OMEGA:g} rad/s"
    )
    rows = [
        "| engine | parallelism | particle-steps/s | ns per particle-step | contacts per body "
        "| ours / peer |",
        "|---|---|---|---|---|---|",
    ]

    def row(name, par, rate, cpb, ratio):
        ns = None if not rate else 1e9 / rate
        rows.append(f"| {name} | {par} | {_fmt(rate)} | {_fmt(ns, '.0f')} | {cpb} | {ratio} |")

    cpb_ours = (
        "n/a"
        if r.get("contacts_per_body") is None
        else f"{r['contacts_per_body']:.2f} ({r['contacts_per_body_pairs']:.2f} disk-disk)"
    )
    row("undulate dem_core (all physics)", "1 thread", r.get("ours_1t"), cpb_ours, "")
    strips = r.get("strips_all")
    row("undulate dem_core (all physics)", f"1 thread, {strips} strips", r.get("ours_strips_1t"),
        cpb_ours, "")  # fmt: skip
    row("undulate dem_core (all physics)", f"{r.get('threads_all')} threads, {strips} strips",
        r.get("ours_all"), cpb_ours, "")  # fmt: skip
    names = {"lammps": "LAMMPS", "liggghts": "LIGGGHTS"}
    for engine in peers.ENGINES:
        version = (r.get("versions") or {}).get(engine) or f"{names[engine]} (not installed)"
        for key, par, ours in ((f"{engine}_1t", "1 process", "ours_1t"),
                               (f"{engine}_2p", "2 processes", "ours_all")):  # fmt: skip
            cpb = r.get(f"{key}_contacts_per_body")
            row(
                f"{version}, 2D Hertz, no basal friction",
                par,
                r.get(key),
                "n/a" if cpb is None else f"{cpb:.2f} (disk-disk)",
                _fmt(_ratio(r.get(ours), r.get(key)), ".2f"),
            )
    return head + "\n\n" + "\n".join(rows)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        description="Throughput of dem_core and of the peer engines on the same packing.",
        epilog="See the module docstring for the protocol and what differs from the peers.",
    )
    p.add_argument("--preset", default="paper", help="configuration preset (default: paper)")
    p.add_argument("--packing-fraction", type=float, default=None,
                   help="a key of the preset's packings table (default: the preset's)")  # fmt: skip
    p.add_argument("--steps", type=int, default=20_000, help="timed steps (default 20000)")
    p.add_argument("--warmup", type=int, default=20_000, help="warm-up steps (default 20000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeat", type=int, default=1,
                   help="timed runs per variant, best reported (default 1)")  # fmt: skip
    g = p.add_mutually_exclusive_group()
    g.add_argument("--no-peers", action="store_true", help="do not run LAMMPS / LIGGGHTS")
    g.add_argument("--peers-only", action="store_true", help="skip our timing and JIT probes")
    p.add_argument("--mpirun-args", default="", metavar="ARGS",
                   help="extra mpirun arguments for the 2-process peer runs, e.g. "
                   "'--mca mpi_yield_when_idle 1' on a shared machine")  # fmt: skip
    p.add_argument("--keep-inputs", metavar="DIR", default=None,
                   help="copy the peers' inputs, data files and logs into DIR")  # fmt: skip
    args = p.parse_args(argv)
    if args.steps <= 0 or args.warmup < 0 or args.repeat < 1:
        p.error("--steps must be > 0, --warmup >= 0 and --repeat >= 1")

    from dem_core import load_config

    cfg = load_config(args.preset)
    revision = dem_core_revision()  # at the start: other people may be editing dem_core
    log(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, numba {numba.__version__} "
        f"(NUMBA_NUM_THREADS = {numba.config.NUMBA_NUM_THREADS}, "
        f"threading layer {numba.config.THREADING_LAYER}), load {load_average()}")  # fmt: skip
    sim, prep, cached = prepare(cfg, args.packing_fraction, args.seed)
    sim.set_drive(F0=F0, omega=OMEGA, phase=0.0)
    start = copy.deepcopy(sim)  # the peers start from the same driven state at rest

    n = sim.system.n
    result: dict = {
        "preset": cfg.name,
        "n_bodies": n,
        "packing_fraction": sim.system.metadata.get("packing_fraction"),
        "seed": args.seed,
        "steps": args.steps,
        "warmup": args.warmup,
        "repeat": args.repeat,
        "dt": sim.system.dt,
        "F0": F0,
        "omega": OMEGA,
        "contacts_per_body": None,
        "contacts_per_body_pairs": None,
        "ours_1t": None,
        "ours_strips_1t": None,
        "ours_all": None,
        "threads_all": int(numba.config.NUMBA_NUM_THREADS),
        "preparation_s": prep,
        **cached,
        "jit_cold_s": None,
        "jit_cached_s": None,
    }
    if not args.peers_only:
        result.update(time_ours(sim, args.steps, args.warmup, args.repeat))
        result.update(jit_startup())
    if not args.no_peers:
        mpirun_args = tuple(shlex.split(args.mpirun_args))
        result["mpirun_args"] = list(mpirun_args)
        result.update(
            run_peers(start, cfg, args.steps, args.warmup, args.keep_inputs, args.repeat,
                      mpirun_args)
        )  # fmt: skip
    else:
        for engine in peers.ENGINES:
            for suffix in ("1t", "2p"):
                result[f"{engine}_{suffix}"] = None
        result["peer_errors"] = {"all": "--no-peers"}
        result["versions"] = {engine: peers.engine_version(engine) for engine in peers.ENGINES}
    for engine in peers.ENGINES:
        result[f"ratio_{engine}_1t"] = _ratio(result.get("ours_1t"), result.get(f"{engine}_1t"))
        result[f"ratio_{engine}_2p"] = _ratio(result.get("ours_all"), result.get(f"{engine}_2p"))
    if result.get("ours_1t") and result.get("ours_all"):
        result["speedup_all_threads"] = result["ours_all"] / result["ours_1t"]
    result["dem_core_revision"] = revision
    result["cpu"] = platform.machine()
    result["cpu_count"] = os.cpu_count()
    result["load_avg_end"] = load_average()
    result["command"] = "python benchmarks/throughput.py " + " ".join(
        sys.argv[1:] if argv is None else argv
    )

    log("")
    log(markdown_table(result))
    for key, why in (result.get("peer_errors") or {}).items():
        log(f"- {key}: null because {why}")
    log("")
    clean = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in result.items()
    }
    print(json.dumps(clean), flush=True)


if __name__ == "__main__":
    main()
