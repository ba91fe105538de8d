"""`make demo`: the paper's forcing on the small preset, a short run, HDF5 + a figure.

This is a reduced domain (the `small` preset, 0.12 m x 0.08 m, ~500 grains) and a short physical
time; it is not the paper's configuration. It prints the basal rule that ran (and where to read how
it compares with the paper), the intruder's progress and the energy balance.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from dem_core import load_config
from dem_core.preparation.cache import paper_system
from dem_core.storage.trajectory import TrajectoryWriter, read_trajectory

from .verdict import rule_line


def main(argv: list[str] | None = None) -> None:
    from ..common.cli_args import OneLineParser, integer, number

    p = OneLineParser(prog="python -m agents.sweeps.demo", description=__doc__)
    p.add_argument("--preset", default="small")
    p.add_argument("--packing-fraction", type=number(0.0, lo_open=True, hi=1.0), default=None)
    p.add_argument("--F0", type=number(0.0), default=None, help="force amplitude, N")
    p.add_argument("--omega", type=number(0.0), default=None, help="angular frequency, rad/s")
    p.add_argument("--time", type=number(0.0, lo_open=True), default=0.2,
                   help="physical time to simulate, s")
    p.add_argument("--seed", type=integer(0), default=0)
    p.add_argument("--out", default="demo_output")
    args = p.parse_args(argv)

    cfg = load_config(args.preset)
    t0 = time.perf_counter()
    sim = paper_system(cfg, args.packing_fraction, args.seed)
    if args.F0 is not None or args.omega is not None:
        sim.set_drive(F0=args.F0, omega=args.omega, phase=0.0)
    prep = time.perf_counter() - t0
    F0, omega = sim.drive_amplitude, sim.drive_omega
    phi = sim.system.metadata["packing_fraction"]
    print(
        f"preset {cfg.name} (reduced domain {cfg.box.length_x} m x {cfg.box.length_y} m, "
        f"{sim.system.n} bodies, phi = {phi}); prepared in {prep:.1f} s"
    )
    print(f"drive |F0 cos wt| i + F0 sin wt j with F0 = {F0} N, omega = {omega} rad/s")
    print(rule_line(sim.system.basal_rule, sim.system.basal_rule_of_intruder))

    sample_every = 125  # 0.4 ms at dt = 3.2e-6 s
    n_samples = int(round(args.time / (sim.system.dt * sample_every)))
    steps = n_samples * sample_every
    x0, _ = sim.intruder_position
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    attrs = {
        "preset": cfg.name,
        "reduced_domain": cfg.name != "paper",
        "packing_fraction": phi,
        "F0": F0,
        "omega": omega,
        "seed": args.seed,
    }
    t0 = time.perf_counter()
    # an H5MD trajectory of the intruder (dem_core.storage.trajectory), written atomically on exit
    with TrajectoryWriter(out / "demo.h5", sim, intruder_every=sample_every, attrs=attrs,
                          config=cfg, energies=False) as tw:  # fmt: skip
        tw.run(sim, steps)
    wall = time.perf_counter() - t0
    t = read_trajectory(out / "demo.h5")
    series = np.c_[t["time"], t["x"], t["y"], t["vx"], t["vy"]]
    e = sim.energy()
    x1, y1 = sim.intruder_position
    print(
        f"simulated {sim.time:.3f} s ({steps} steps) in {wall:.1f} s: "
        f"{sim.system.n * steps / wall:.3g} particle-steps/s"
    )
    print(
        f"intruder progress dx = {1e3 * (x1 - x0):.3f} mm (target at x_f = "
        f"{1e3 * cfg.intruder.target_x:.0f} mm), y = {1e3 * y1:.3f} mm"
    )
    print(
        f"energy: drive work {e.drive_work:.4e} J = d(kinetic + elastic) "
        f"{e.mechanical - e.initial_mechanical:.4e} J + dissipated {e.dissipated:.4e} J "
        f"(basal {e.dissipated_basal:.3e}, normal damping {e.dissipated_normal_damping:.3e}, "
        f"tangential damping {e.dissipated_tangential_damping:.3e}, "
        f"Coulomb slip {e.dissipated_coulomb_slip:.3e}); "
        f"balance error {100 * e.relative_balance_error:.4f} % of the drive work"
    )

    _plot(out / "demo.png", series, sim, cfg)
    print(f"wrote {out / 'demo.h5'} and {out / 'demo.png'}")


def _plot(path: Path, series: np.ndarray, sim, cfg) -> None:
    from matplotlib.collections import EllipseCollection

    from ..common.figures import subplots

    fig, (ax0, ax1) = subplots(1, 2, figsize=(11, 4))
    b, st = sim.system.bodies, sim.state
    d = 2 * b.radius
    coll = EllipseCollection(
        d, d, np.zeros_like(d), units="xy", offsets=np.c_[st.x, st.y],
        offset_transform=ax0.transData, facecolors=np.where(b.kind == 1, "k", "0.75"),
        edgecolors="0.3", linewidths=0.2,
    )  # fmt: skip
    ax0.add_collection(coll)
    ax0.plot(series[:, 1], series[:, 2], "r-", lw=1)
    x_lo, x_hi, y_lo, y_hi = sim.system.box
    ax0.set_xlim(x_lo, x_hi)
    ax0.set_ylim(y_lo, y_hi)
    ax0.set_aspect("equal")
    ax0.set_title(f"{cfg.name} preset (reduced domain): final state and intruder path")
    speed = np.hypot(series[:, 3], series[:, 4])
    ax1.semilogy(series[:, 0], np.maximum(speed, 1e-7))
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("|V| (m/s)")
    ax1.set_title("intruder speed")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
