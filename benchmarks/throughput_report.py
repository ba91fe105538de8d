"""The throughput benchmark's result: the rounds aggregated, and the Markdown table of them.

``benchmarks/throughput.py`` times every variant once per round (points 3-4 of its docstring);
:func:`aggregate` turns the windows into the JSON fields (per variant and per ratio the median
over the rounds, ``_range`` [min, max] and ``_rounds``), :func:`markdown_table` into the README's
table.
"""

from __future__ import annotations

import math
import statistics

from benchmarks import peers
from benchmarks.windows import Window

OURS = ("ours_1t", "ours_strips_1t", "ours_all")
PEER_KEYS = tuple(f"{e}_{s}" for e in peers.ENGINES for s in ("1t", "2p"))
# Ratios computed within each round: name -> (numerator, denominator).
RATIOS = {
    **{f"ratio_{e}_1t": ("ours_1t", f"{e}_1t") for e in peers.ENGINES},
    **{f"ratio_{e}_2p": ("ours_all", f"{e}_2p") for e in peers.ENGINES},
    "speedup_all_threads": ("ours_all", "ours_1t"),
    "ratio_strips_1t": ("ours_strips_1t", "ours_1t"),
}


# -------------------------------------------------------------------------------- the aggregation


def median_range(values) -> tuple[float | None, list[float] | None]:
    """Median and [min, max] of the non-null values; (None, None) when there are none."""
    vals = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return None, None
    return statistics.median(vals), [min(vals), max(vals)]


def round_ratios(rates: dict[str, list[float | None]], n_rounds: int) -> dict[str, list]:
    """Each ratio of :data:`RATIOS`, round by round: both terms from the same round."""
    out = {}
    for name, (num, den) in RATIOS.items():
        a, b = rates.get(num) or [None] * n_rounds, rates.get(den) or [None] * n_rounds
        out[name] = [x / y if x is not None and y else None for x, y in zip(a, b, strict=True)]
    return out


def aggregate(windows: dict[str, list[Window | None]], n_rounds: int) -> dict:
    """The JSON fields of the rounds: per variant and per ratio the median (the plain key),
    ``_range`` [min, max] and ``_rounds``; per variant the wall and CPU time, load and steal of
    every round. Variants or rounds that did not run are None."""
    out: dict = {}
    rates: dict[str, list[float | None]] = {}
    for key in OURS + PEER_KEYS:
        ws = windows.get(key) or [None] * n_rounds
        rates[key] = [w.rate if w is not None else None for w in ws]
        out[key], out[f"{key}_range"] = median_range(rates[key])
        out[f"{key}_rounds"] = rates[key]
        out[f"{key}_runs"] = rates[key]  # the name before rounds (then: the repeats)

        def col(attr: str, ws=ws) -> list:
            return [getattr(w, attr) if w is not None else None for w in ws]

        out[f"{key}_wall_s_rounds"] = col("wall_s")
        out[f"{key}_cpu_s_rounds"] = col("cpu_s")
        out[f"{key}_cpu_use_rounds"] = col("cpu_use")
        out[f"{key}_cpu_use"] = median_range(col("cpu_use"))[0]
        out[f"load_avg_before_{key}"] = col("load_avg")
        out[f"{key}_steal_frac_rounds"] = col("steal_frac")
        out[f"{key}_busy_cpus_rounds"] = col("busy_cpus")
        if key in PEER_KEYS:
            out[f"{key}_process_wall_s_rounds"] = col("process_wall_s")
            out[f"{key}_loop_time_s"] = median_range(col("wall_s"))[0]
            extras = [w.extra if w is not None else {} for w in ws]
            cpbs = [e.get("contacts_per_body") for e in extras]
            out[f"{key}_contacts_per_body"] = median_range(cpbs)[0]
            builds = [e.get("neighbour_builds") for e in extras]
            out[f"{key}_neighbour_builds_timed"] = median_range(builds)[0]
            own = [e.get("engine_cpu_use_percent") for e in extras]
            out[f"{key}_cpu_use_percent"] = median_range(own)[0]
    for name, values in round_ratios(rates, n_rounds).items():
        out[name], out[f"{name}_range"] = median_range(values)
        out[f"{name}_rounds"] = values
    steal = [w.steal_frac for ws in windows.values() for w in ws if w is not None]
    busy = {k: median_range([w.busy_cpus for w in ws if w is not None])[0]
            for k, ws in windows.items()}  # fmt: skip
    out["steal_frac_range"] = median_range(steal)[1]
    out["busy_cpus_median"] = busy
    return out


# ----------------------------------------------------------------------------------------- report


def _fmt(v, spec=".3g"):
    return "n/a" if v is None else format(v, spec)


def _spread(r: dict, key: str, spec: str = ".3g") -> str:
    med, rng = r.get(key), r.get(f"{key}_range")
    if med is None:
        return "n/a"
    if not rng or len([v for v in (r.get(f"{key}_rounds") or []) if v is not None]) < 2:
        return format(med, spec)
    return f"{format(med, spec)} [{format(rng[0], spec)}, {format(rng[1], spec)}]"


def markdown_table(r: dict) -> str:
    n_ok = len([v for v in (r.get("ours_1t_rounds") or []) if v is not None])
    steal = r.get("steal_frac_range")
    head = (
        f"{r['n_bodies']} bodies ({r['preset']}, phi = {r['packing_fraction']}), dt = 3.2e-6 s, "
        f"driven F0 = {r['F0']} N, omega = {r['omega']:g} rad/s; {r['warmup']} warm-up steps "
        f"once per "
        f"engine, then {r['rounds']} interleaved rounds of {r['steps']} timed steps per variant; "
        f"median [min, max] over the rounds, each ratio computed within a round.\n"
        f"Commit {r.get('dem_core_revision')}, {r.get('date')}, {r.get('nproc')} CPUs (nproc) "
        f"of {r.get('cpu_model')}, load average {_fmt(r.get('load_avg_start'), '.2f')} at the "
        f"start, steal "
        + ("n/a" if not steal else f"{100 * steal[0]:.1f}-{100 * steal[1]:.1f}%")
        + f" during the windows ({n_ok} rounds of ours ran)."
    )
    rows = [
        "| engine | parallelism | particle-steps/s | ns per particle-step | CPU use | busy CPUs "
        "| contacts per body | ours / peer |",
        "|---|---|---|---|---|---|---|---|",
    ]
    busy = r.get("busy_cpus_median") or {}

    def row(name, par, key, cpb, ratio):
        rate = r.get(key)
        ns = None if not rate else 1e9 / rate
        rows.append(f"| {name} | {par} | {_spread(r, key)} | {_fmt(ns, '.0f')} "
                    f"| {_fmt(r.get(f'{key}_cpu_use'), '.2f')} | {_fmt(busy.get(key), '.2f')} "
                    f"| {cpb} | {ratio} |")  # fmt: skip

    cpb_ours = (
        "n/a"
        if r.get("contacts_per_body") is None
        else f"{r['contacts_per_body']:.2f} ({r['contacts_per_body_pairs']:.2f} disk-disk)"
    )
    ours = "undulate dem_core (all physics)"
    strips = r.get("strips_all")
    row(ours, "1 thread", "ours_1t", cpb_ours, "")
    row(ours, f"1 thread, {strips} strips", "ours_strips_1t", cpb_ours,
        f"{_spread(r, 'ratio_strips_1t', '.2f')} of 1 thread")  # fmt: skip
    row(ours, f"{r.get('threads_all')} threads, {strips} strips", "ours_all", cpb_ours,
        f"{_spread(r, 'speedup_all_threads', '.2f')} x 1 thread")  # fmt: skip
    names = {"lammps": "LAMMPS", "liggghts": "LIGGGHTS"}
    for engine in peers.ENGINES:
        version = (r.get("versions") or {}).get(engine) or f"{names[engine]} (not installed)"
        for suffix, par in (("1t", "1 process"), ("2p", "2 processes")):
            key = f"{engine}_{suffix}"
            cpb = r.get(f"{key}_contacts_per_body")
            row(f"{version}, 2D Hertz, no basal friction", par, key,
                "n/a" if cpb is None else f"{cpb:.2f} (disk-disk)",
                _spread(r, f"ratio_{engine}_{suffix}", ".2f"))  # fmt: skip
    foot = ("CPU use: CPU time per wall second of the window (ours) or of the whole engine process "
            "(peers); busy CPUs: the machine's, from /proc/stat over the same span.")  # fmt: skip
    return head + "\n\n" + "\n".join(rows) + "\n\n" + foot
