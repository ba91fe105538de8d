"""Throughput of the DEM core and of the peer engines on the same packing, in interleaved rounds.

The reported run (the defaults: paper preset, 7 rounds of 10,000 timed steps; about 7-9 minutes on
a quiet 2-core machine, well under 15), on an otherwise idle machine:

    nice -n 0 python benchmarks/throughput.py

Other uses:

    python benchmarks/throughput.py --preset small --steps 500 --warmup 500 --rounds 2  # smoke
    python benchmarks/throughput.py --no-peers               # ours only (same rounds)
    python benchmarks/throughput.py --peers-only --keep-inputs peer_inputs/

The peers are the Debian packages (Debian 12: LAMMPS 29 Sep 2021, LIGGGHTS-PUBLIC 3.8.0; they bring
Open MPI's ``mpirun`` for the 2-process runs):

    sudo apt-get update && sudo apt-get install -y lammps liggghts    # gives lmp, liggghts, mpirun

Without them the peers' figures are null (with the reason) and ours are still measured.

Protocol (why: a shared machine's speed drifts over minutes, and timing each engine in its own
block of minutes put that drift on the ratios; see issue 14):

1. The packing: ``prepare_packing(preset, packing_fraction, seed)`` (timed: ``preparation_s``), and
   ``dem_core.preparation.cache.cached_packing`` if that module exists (``preparation_cached_s``: a
   cache hit). Paper preset: phi = 0.807, 8416 bodies (5131 small + 3284 large grains + the
   intruder). The intruder is driven by the paper's force, F0 = 0.8 N, omega = 100 rad/s, phase 0 at
   the start.
2. Warm-up, once per engine, outside every timed window: ours runs ``--warmup`` steps (default
   20,000; they also compile) and exercises each thread setting once on a throwaway copy. Each
   peer (if installed) runs the same ``--warmup`` steps from the same start (the prepared packing
   at rest, drive on from step 0) in one process and writes a restart file (``write_restart``):
   its atoms, step counter (so the drive's phase goes on) and contact histories (a run from it
   ends bit for bit where an uninterrupted run ends, except LAMMPS's wall contacts, ~2e-5
   relative after 40 steps, unexplained: tests/test_benchmark_inputs.py). This is paid once,
   not once per round (``--peer-warmup each`` instead re-runs the warm-up in every round's engine
   process, as the benchmark did before rounds; the warm-up is then still outside the timed
   window but the benchmark takes ~2x longer).
3. ``--rounds`` rounds (default 7, at least 5 for reported figures). Each round times every variant
   once, in this order, rotated by one place per round so that no variant always comes first:
   ours on 1 thread with 1 strip (``ours_1t``, the serial run), LAMMPS on 1 process
   (``lammps_1t``), LIGGGHTS on 1 process (``liggghts_1t``), ours with one strip per thread on 1
   thread (``ours_strips_1t``: the cost of the decomposition), the same on all threads
   (``ours_all``, ``numba.config.NUMBA_NUM_THREADS``), LAMMPS and LIGGGHTS on 2 processes
   (``*_2p``, ``mpirun --allow-run-as-root -np 2``). Every window advances ``--steps`` steps
   (default 10,000) from the same warmed-up state: ours from a ``copy.deepcopy`` of it (the copy
   is outside the window), the peers from the restart file in a fresh engine process, timed by
   the engine's own "Loop time" of the timed run, which leaves out reading the restart, the
   first neighbour build and MPI start-up. So every round does the same work and the rounds
   differ only by the machine's noise.
4. Per round, the ratios of variants timed minutes apart at most: ``ratio_<peer>_1t`` = ours_1t /
   <peer>_1t, ``ratio_<peer>_2p`` = ours_all / <peer>_2p, ``speedup_all_threads`` = ours_all /
   ours_1t, ``ratio_strips_1t`` = ours_strips_1t / ours_1t. Reported: the median over the rounds
   (the key itself, as before rounds: ``ratio_lammps_1t`` etc. and each rate ``ours_1t`` etc.),
   ``<key>_range`` [min, max], and ``<key>_rounds`` (every round, null where a run failed).
5. Beside each window's wall time: its CPU time (ours: ``time.process_time`` over the window, all
   threads of this process; the peers: ``getrusage(RUSAGE_CHILDREN)`` around the engine process,
   MPI ranks included, which covers the whole process, start-up included, so its ``cpu_use`` is
   CPU / process wall time), the 1-minute load average before the window, and from ``/proc/stat``
   (where the OS has it) diffed across the window (the whole engine process for the peers): the
   share of steal time (a hypervisor running someone else on our CPUs) and how many CPUs were
   busy (user + nice + system + irq; ~1 for a 1-thread window on a quiet machine, more means
   something else ran).
6. JIT start-up: ``import dem_core`` + a first tiny run in a subprocess with a fresh, empty
   ``NUMBA_CACHE_DIR`` (``jit_cold_s``), then the same command again with that cache now warm
   (``jit_cached_s``); before the rounds, outside them.

A Markdown table for the README (medians and [min, max], with the commit, ``nproc`` and CPU model)
is printed before the last line, which is one JSON object. All of our physics is on in our runs:
basal friction, the energy ledger, the overlap/NaN guards. ``OMP_WAIT_POLICY`` is recorded
(default: unset; ``active`` would keep the OpenMP team spinning after our runs and steal a core
from the peers), and so is the threading layer. The runs with the strips on 1 thread and on all
threads must end in the same state bit for bit (``all_threads_same_state``).

This module runs the protocol (the packing, our variants, the JIT probe, the peers' windows, the
rounds, ``main``); the peers' inputs and engine runs are in ``benchmarks/peers.py``, a window's
record and the machine's conditions in ``benchmarks/windows.py``, the aggregation of the rounds
and the table in ``benchmarks/throughput_report.py``.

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
import datetime as _dt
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
from benchmarks.throughput_report import OURS, PEER_KEYS, aggregate, markdown_table  # noqa: E402
from benchmarks.windows import (  # noqa: E402
    Window,
    cpu_model,
    cpu_window,
    load_average,
    proc_stat,
    usable_cpus,
)

F0, OMEGA = 0.8, 100.0  # the paper's forcing (Eq. 3)
# Index strips of the threaded runs (Simulation.strips): one per thread. On the paper system and
# 2 threads, 2 strips gave 1.89x over one thread, 4 strips 1.87x, 8 strips 1.80x (kernel_ab.py,
# 7 rounds, medians): fewer strips, fewer crossing pairs whose share is parked for the partner.
STRIPS_PER_THREAD = 1
DEFAULT_ROUNDS = 7
DEFAULT_STEPS = 10_000
DEFAULT_WARMUP = 20_000

# One round, in this order (rotated by one place per round): each peer variant sits next to the
# variant of ours it is compared with, so a ratio's two terms are timed close together.
ROUND_ORDER = ("ours_1t", "lammps_1t", "liggghts_1t", "ours_strips_1t", "ours_all", "lammps_2p",
               "liggghts_2p")  # fmt: skip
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


# ------------------------------------------------------------------------------------ preparation


def prepare(cfg, packing_fraction, seed):
    """(simulation, preparation_s, cached info dict)."""
    from dem_core.preparation.packing import prepare_packing

    t0 = time.perf_counter()
    sim = prepare_packing(cfg, packing_fraction, seed)
    prep = time.perf_counter() - t0
    log(f"packing: {sim.system.n} bodies prepared in {prep:.1f} s (prepare_packing, cold)")
    cached = {"preparation_cached_s": None, "preparation_cache_first_call_s": None, "cache": None}
    try:
        from dem_core.preparation.cache import cached_packing
    except ImportError:
        cached["cache"] = "dem_core.preparation.cache not present"
        log("packing cache: dem_core.preparation.cache not present, skipped")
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


class Ours:
    """Our three variants, each window from a copy of one warmed-up state."""

    def __init__(self, sim, steps: int, warmup: int, n_cpus: int):
        self.steps, self.n_cpus = steps, n_cpus
        self.all_threads = int(numba.config.NUMBA_NUM_THREADS)
        self.strips_all = STRIPS_PER_THREAD * self.all_threads if self.all_threads > 1 else 1
        self.setting = {"ours_1t": (1, 1), "ours_strips_1t": (1, self.strips_all),
                        "ours_all": (self.all_threads, self.strips_all)}  # fmt: skip
        t0 = time.perf_counter()
        sim.run(warmup)
        self.warmup_s = time.perf_counter() - t0
        log(f"ours: warm-up {warmup} steps (compile included) in {self.warmup_s:.1f} s")
        self.sim = sim
        # Exercise each thread setting once on a throwaway copy, so that nothing the kernel might
        # compile or allocate per thread count lands in a timed window.
        primer = copy.deepcopy(sim)
        for threads, strips in self.setting.values():
            numba.set_num_threads(threads)
            primer.strips = strips
            primer.run(min(200, max(steps, 1)))
        del primer
        numba.set_num_threads(self.all_threads)
        self.finals: dict = {}

    def info(self) -> dict:
        layer = numba.threading_layer() if self.all_threads > 1 else None
        return {
            "threads_all": self.all_threads,
            "strips_all": self.strips_all,
            "warmup_s": self.warmup_s,
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "threading_layer": layer,
        }

    def measure(self, key: str) -> Window:
        threads, strips = self.setting[key]
        run = copy.deepcopy(self.sim)  # every window starts from the same warmed-up state
        run.strips = strips
        numba.set_num_threads(threads)
        rebuilds0 = run.stats().neighbour_rebuilds
        w = Window(load_avg=load_average())
        stat0 = proc_stat()
        cpu0 = time.process_time()  # this process, all threads: the OpenMP team included
        t0 = time.perf_counter()
        run.run(self.steps)
        w.wall_s = time.perf_counter() - t0
        w.cpu_s = time.process_time() - cpu0
        w.__dict__.update(cpu_window(stat0, proc_stat(), self.n_cpus))
        numba.set_num_threads(self.all_threads)
        w.rate = self.sim.system.n * self.steps / w.wall_s
        stats = run.stats()
        w.extra["neighbour_rebuilds"] = stats.neighbour_rebuilds - rebuilds0
        w.extra["contacts"] = stats.contacts
        self.finals[key] = run
        log(f"  {key:15s} {threads} thread(s), {strips} strip(s): {w.rate:.4g} particle-steps/s "
            f"({1e9 / w.rate:.0f} ns), CPU {w.cpu_use:.2f}, {stats.contacts} contacts, "
            f"{w.extra['neighbour_rebuilds']} rebuilds{_conditions(w)}")  # fmt: skip
        return w

    def summary(self) -> dict:
        n = self.sim.system.n
        a, b = self.finals.get("ours_strips_1t"), self.finals.get("ours_all")
        ref = a if a is not None else next(iter(self.finals.values()), None)
        out: dict = {}
        if ref is not None:
            out["contacts_per_body"] = 2.0 * ref.stats().contacts / n
            out["contacts_per_body_pairs"] = 2.0 * pair_contacts(ref) / n
            out["held_fraction"] = ref.stats().held_bodies / n
            out["intruder_x_after"] = ref.intruder_position[0]
        if a is not None and b is not None:
            out["all_threads_same_state"] = bool(
                np.array_equal(a.state.x, b.state.x) and np.array_equal(a.state.vx, b.state.vx)
            )
        return out


def _conditions(w: Window) -> str:
    steal = "n/a" if w.steal_frac is None else f"{100 * w.steal_frac:.1f}%"
    busy = "n/a" if w.busy_cpus is None else f"{w.busy_cpus:.2f}"
    return f" (load {w.load_avg}, busy CPUs {busy}, steal {steal})"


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


class Peers:
    """LAMMPS and LIGGGHTS, warmed up once each; one fresh engine process per timed window."""

    def __init__(self, start, cfg, steps: int, warmup: int, work: Path, n_cpus: int,
                 mpirun_args: tuple[str, ...] = (), warmup_mode: str = "restart"):  # fmt: skip
        self.steps, self.warmup, self.n_cpus = steps, warmup, n_cpus
        self.mpirun_args, self.mode = mpirun_args, warmup_mode
        self.inputs: dict[str, Path] = {}  # engine -> the input each window runs
        self.errors: dict[str, str] = {}  # variant key -> why it has no figure
        self.commands: dict[str, str] = {}
        self.versions: dict[str, str | None] = {"mpirun": peers.mpirun_version()}
        self.warmups: dict[str, dict] = {}
        for engine in peers.ENGINES:
            self.versions[engine] = peers.engine_version(engine)
            keys = (f"{engine}_1t", f"{engine}_2p")
            if peers.find_executable(engine) is None:
                for key in keys:
                    self.errors[key] = f"{peers.EXECUTABLES[engine]} not installed"
                log(f"{engine}: skipped ({self.errors[keys[0]]})")
                continue
            if peers.find_mpirun() is None:
                self.errors[keys[1]] = "mpirun not found"
            d = work / engine
            try:
                if warmup_mode == "each":
                    self.inputs[engine] = peers.WRITERS[engine](sim=start, directory=d,
                        steps=steps, warmup=warmup, config=cfg)  # fmt: skip
                    continue
                path = peers.WRITERS[engine](sim=start, directory=d, steps=steps, warmup=warmup,
                                             config=cfg, phase="warmup")  # fmt: skip
                timed = peers.WRITERS[engine](sim=start, directory=d, steps=steps, warmup=warmup,
                                              config=cfg, phase="timed")  # fmt: skip
            except Exception as exc:  # noqa: BLE001 - report, go on with the other engine
                for key in keys:
                    self.errors[key] = f"input writer failed: {type(exc).__name__}: {exc}"
                log(f"{engine}: {self.errors[keys[0]]}")
                continue
            # The warm-up: once, one process, outside every timed window.
            res = peers.run_engine(engine, path, procs=1, steps=warmup, timeout=3600,
                                   phase="warmup")  # fmt: skip
            if not res.ok or not (d / peers.RESTART_FILE).exists():
                why = res.error or f"no {peers.RESTART_FILE} written"
                for key in keys:
                    self.errors[key] = f"warm-up failed: {why}"
                log(f"{engine} warm-up FAILED: {why}\n{res.output_tail[-1500:]}")
                continue
            self.warmups[engine] = {
                "warmup_s": res.wall_s,
                "warmup_rate": res.particle_steps_per_s,
                "contacts_per_body_after_warmup": res.contacts_per_body,
            }
            log(f"{self.versions[engine]}: warm-up {warmup} steps in {res.wall_s:.1f} s (process), "
                f"{res.contacts_per_body} contacts per body after it; restart written")  # fmt: skip
            self.inputs[engine] = timed

    def keys(self) -> list[str]:
        return [k for k in PEER_KEYS if k not in self.errors]

    def measure(self, key: str) -> Window:
        engine, suffix = key.split("_")
        procs = 1 if suffix == "1t" else 2
        path = self.inputs[engine]
        w = Window(load_avg=load_average())
        stat0 = proc_stat()
        res = peers.run_engine(
            engine, path, procs=procs, steps=self.steps, timeout=3600,
            mpirun_args=self.mpirun_args if procs > 1 else (),
            phase="both" if self.mode == "each" else "timed",
        )  # fmt: skip
        # /proc/stat can only be read around the whole engine process, start-up included
        w.__dict__.update(cpu_window(stat0, proc_stat(), self.n_cpus))
        self.commands[key] = f"cd {path.parent.name} && {res.command}"
        w.process_wall_s, w.cpu_s = res.wall_s, res.cpu_s
        if not res.ok:
            w.error = res.error
            log(f"  {key:15s} FAILED: {res.error}\n{res.output_tail[-1500:]}")
            return w
        w.rate, w.wall_s = res.particle_steps_per_s, res.loop_time_s
        w.extra = {"contacts_per_body": res.contacts_per_body,
                   "neighbour_builds": res.neighbor_builds,
                   "engine_cpu_use_percent": res.cpu_use_percent}  # fmt: skip
        cpu = "" if w.cpu_use is None else f", CPU {w.cpu_use:.2f} (process)"
        log(f"  {key:15s} {procs} process(es): {w.rate:.4g} particle-steps/s "
            f"({1e9 / w.rate:.0f} ns; loop {res.loop_time_s:.2f} s of {res.wall_s:.2f} s){cpu}, "
            f"{res.contacts_per_body} contacts per body, {res.neighbor_builds} neighbour builds"
            f"{_conditions(w)}")  # fmt: skip
        return w


def run_rounds(variants: dict, n_rounds: int) -> tuple[dict[str, list[Window | None]], list]:
    """``variants``: key -> a callable timing one window. Returns the windows and round times."""
    order = [k for k in ROUND_ORDER if k in variants]
    windows: dict[str, list[Window | None]] = {k: [None] * n_rounds for k in order}
    durations = []
    t_start = time.perf_counter()
    for r in range(n_rounds):
        t0 = time.perf_counter()
        this = order[r % len(order) :] + order[: r % len(order)] if order else []
        log(f"round {r + 1}/{n_rounds}: {', '.join(this)}")
        for key in this:
            try:
                windows[key][r] = variants[key](key)
            except Exception as exc:  # noqa: BLE001 - one failed window must not lose the rest
                windows[key][r] = Window(error=f"{type(exc).__name__}: {exc}")
                log(f"  {key}: FAILED: {windows[key][r].error}")
        durations.append(time.perf_counter() - t0)
        if r == 0 and n_rounds > 1:
            eta = durations[0] * (n_rounds - 1)
            log(f"round 1 took {durations[0]:.0f} s; the other {n_rounds - 1} will take about "
                f"{eta / 60:.1f} min")  # fmt: skip
    log(f"rounds: {time.perf_counter() - t_start:.0f} s in all")
    return windows, durations


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        description="Throughput of dem_core and of the peer engines on the same packing, "
        "in interleaved rounds.",
        epilog="See the module docstring for the protocol and what differs from the peers.",
    )
    p.add_argument("--preset", default="paper", help="configuration preset (default: paper)")
    p.add_argument("--packing-fraction", type=float, default=None,
                   help="a key of the preset's packings table (default: the preset's)")  # fmt: skip
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                   help=f"timed steps per window (default {DEFAULT_STEPS})")  # fmt: skip
    p.add_argument("--warmup", type=int, default=DEFAULT_WARMUP,
                   help=f"warm-up steps, once per engine (default {DEFAULT_WARMUP})")  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rounds", "--repeat", dest="rounds", type=int, default=DEFAULT_ROUNDS,
                   help=f"interleaved rounds (default {DEFAULT_ROUNDS}; reported figures: >= 5). "
                   "--repeat is its old name")  # fmt: skip
    p.add_argument("--peer-warmup", choices=("restart", "each"), default="restart",
                   help="restart: warm each peer up once, time every round from its restart "
                   "file (default); each: warm up again in each round's process")  # fmt: skip
    g = p.add_mutually_exclusive_group()
    g.add_argument("--no-peers", action="store_true", help="do not run LAMMPS / LIGGGHTS")
    g.add_argument("--peers-only", action="store_true", help="skip our timing and JIT probes")
    p.add_argument("--no-jit-probe", action="store_true", help="skip the JIT start-up probes")
    p.add_argument("--mpirun-args", default="", metavar="ARGS",
                   help="extra mpirun arguments for the 2-process peer runs, e.g. "
                   "'--mca mpi_yield_when_idle 1' on a shared machine")  # fmt: skip
    p.add_argument("--keep-inputs", metavar="DIR", default=None,
                   help="copy the peers' inputs, data, restarts and logs into DIR")  # fmt: skip
    args = p.parse_args(argv)
    if args.steps <= 0 or args.warmup < 0 or args.rounds < 1:
        p.error("--steps must be > 0, --warmup >= 0 and --rounds >= 1")
    if args.rounds < 5:
        log(f"note: {args.rounds} round(s); reported figures need at least 5")

    from dem_core import load_config

    t_begin = time.perf_counter()
    cfg = load_config(args.preset)
    revision = dem_core_revision()  # at the start: other people may be editing dem_core
    n_cpus = usable_cpus()
    log(f"machine: {platform.machine()}, {cpu_model()}, {n_cpus} CPUs (nproc), "
        f"numba {numba.__version__} (NUMBA_NUM_THREADS = {numba.config.NUMBA_NUM_THREADS}, "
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
        "rounds": args.rounds,
        "repeat": args.rounds,  # the name before rounds
        "round_order": list(ROUND_ORDER),
        "peer_warmup": None if args.no_peers else args.peer_warmup,
        "dt": sim.system.dt,
        "F0": F0,
        "omega": OMEGA,
        "contacts_per_body": None,
        "contacts_per_body_pairs": None,
        "threads_all": int(numba.config.NUMBA_NUM_THREADS),
        "strips_all": None,
        "preparation_s": prep,
        **cached,
        "jit_cold_s": None,
        "jit_cached_s": None,
        "load_avg_start": load_average(),
    }
    variants: dict = {}
    ours = None
    if not args.peers_only:
        ours = Ours(sim, args.steps, args.warmup, n_cpus)
        result.update(ours.info())
        variants.update({k: ours.measure for k in OURS})
        if not args.no_jit_probe:
            result.update(jit_startup())
    work = Path(tempfile.mkdtemp(prefix="undulate-peers-"))
    try:
        if not args.no_peers:
            mpirun_args = tuple(shlex.split(args.mpirun_args))
            result["mpirun_args"] = list(mpirun_args)
            pe = Peers(start, cfg, args.steps, args.warmup, work, n_cpus, mpirun_args,
                       args.peer_warmup)  # fmt: skip
            variants.update({k: pe.measure for k in pe.keys()})
            result["versions"] = pe.versions
            result["peer_warmups"] = pe.warmups
        windows, durations = run_rounds(variants, args.rounds)
        if not args.no_peers:
            result["peer_errors"] = dict(pe.errors)
            for key, ws in windows.items():
                failed = [w.error for w in ws if w is not None and w.error]
                if key in PEER_KEYS and failed:
                    result["peer_errors"][key] = f"{len(failed)} round(s) failed: {failed[0]}"
            result["peer_commands"] = pe.commands
    finally:
        if args.keep_inputs and not args.no_peers:
            dest = Path(args.keep_inputs)
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copytree(work, dest, dirs_exist_ok=True)
            log(f"peer inputs, restarts and logs kept in {dest}")
        shutil.rmtree(work, ignore_errors=True)
    if args.no_peers:
        result["peer_errors"] = {"all": "--no-peers"}
        result["versions"] = {engine: peers.engine_version(engine) for engine in peers.ENGINES}
    result.update(aggregate(windows, args.rounds))
    if ours is not None:
        result.update(ours.summary())
    result["round_s"] = durations
    result["benchmark_wall_s"] = time.perf_counter() - t_begin
    result["dem_core_revision"] = revision
    result["date"] = _dt.date.today().isoformat()
    result["cpu"] = platform.machine()
    result["cpu_model"] = cpu_model()
    result["cpu_count"] = os.cpu_count()
    result["nproc"] = n_cpus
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
