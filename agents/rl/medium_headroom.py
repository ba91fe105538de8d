"""The headroom of the unknown-medium task: what knowing the medium is worth to an open loop.

    python -m agents.rl.medium_headroom search --out runs/medium_headroom [--trials 40]
    python -m agents.rl.medium_headroom evaluate --out runs/medium_headroom
    python -m agents.rl.medium_headroom report

On ``GranularIntruderUnknownMedium-v0`` each episode draws the packing fraction from
:data:`undulate_env.UNKNOWN_MEDIUM_PACKING_FRACTIONS`, and the policy does not see it. An
open-loop schedule must then be one schedule for every medium. ``search`` runs the
leaderboard's CMA-ES search of the schedule family (:func:`agents.rl.leaderboard.tune`) once
per packing fraction (``OUT/phi_<phi>/``: a schedule tuned for that medium, as if it were
known) and once on the mixture (``OUT/mixture/``: every trial plays each training packing under
each packing fraction and scores the mean). Every search has the same number of trials, and the
mixture's trials play more episodes, so the comparison favours the robust schedule.
``evaluate`` replays every tuned schedule, the constant push and the paper's sinusoid under each
packing fraction on the validation packings (one row per episode, appended atomically and
resumed by key). ``report`` writes the headroom: per packing fraction, the paired gain of the
schedule tuned for it over the robust one, and pooled over the mixture.

An episode of the unknown-medium task under packing fraction phi is the episode of
``GranularIntruder-v1`` with ``packing_fraction=phi`` (its observation aside, which the open
loop ignores; a test checks the returns are equal), so the episodes run on v1 with that keyword.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..common.outputs import append_rows, read_rows
from ..common.stats import mean_ci
from .leaderboard import (
    ROW_FIELDS,
    episode_row,
    play_schedule,
    trial_schedule,
    tune,
)

ROOT = Path(__file__).resolve().parents[2]
ENV_ID = "GranularIntruder-v1"
TASK_ID = "GranularIntruderUnknownMedium-v0"
TRAIN_PACKINGS = (0, 1, 2, 3)
#: Validation packings (the test packings 100-163 are never used here).
VALIDATION = tuple(range(8, 24))
EPISODES_CSV = ROOT / "docs" / "unknown_medium_headroom_episodes.csv"
#: The same schedules played in media outside the task's (``evaluate --phis``).
BAND_PROBE_CSV = ROOT / "docs" / "unknown_medium_band_probe_episodes.csv"
#: The same schedules played under other drive forces (``evaluate --F0``).
FORCE_PROBE_CSV = ROOT / "docs" / "unknown_medium_force_probe_episodes.csv"
#: The task's drive force (the small preset's F0, N): rows without an F0 were played at it.
TASK_F0 = 0.8
SEARCH_DIR = ROOT / "docs" / "unknown_medium_search"
REPORT_MD = ROOT / "docs" / "unknown_medium_headroom.md"
MIXTURE = "mixture"
ROBUST = "tuned_mixture"  # the robust open loop: the mixture's schedule
FIELDS = (*ROW_FIELDS, "packing_fraction")
KEY = ("policy", "packing_fraction", "F0", "packing")


def conditions() -> tuple[float, ...]:
    """The task's packing fractions (the registered keyword)."""
    from undulate_env import UNKNOWN_MEDIUM_PACKING_FRACTIONS

    return tuple(float(p) for p in UNKNOWN_MEDIUM_PACKING_FRACTIONS)


def condition_dir(out: Path, phi: float | None) -> Path:
    """Where the search for ``phi`` (None: the mixture) lives."""
    return out / (MIXTURE if phi is None else f"phi_{phi:g}")


def search(out: str | Path, *, trials: int = 40, packings: Sequence[int] = TRAIN_PACKINGS,
           seed: int = 0, verbose: bool = True) -> dict[str, dict[str, Any]]:  # fmt: skip
    """Every search (per packing fraction, then the mixture), each resumable; the best trials."""
    out = Path(out)
    best: dict[str, dict[str, Any]] = {}
    phis = conditions()
    for phi in (*phis, None):
        where = condition_dir(out, phi)
        if verbose:
            print(f"search {where.name}: {trials} trials on packings {list(packings)}", flush=True)
        if phi is None:
            res = tune(where, trials=trials, packings=packings, workers=0, seed=seed,
                       verbose=verbose, conditions=[{"packing_fraction": p} for p in phis])
        else:
            res = tune(where, trials=trials, packings=packings, workers=0, seed=seed,
                       verbose=verbose, env_kwargs={"packing_fraction": phi})  # fmt: skip
        best[where.name] = res
    return best


def best_schedule(where: Path) -> Any:
    """The schedule of the best trial of the search in ``where`` (None: no finished search)."""
    import json

    f = Path(where) / "best.json"
    return trial_schedule(json.loads(f.read_text())["params"]) if f.is_file() else None


def tuned_schedules(out: str | Path) -> list[tuple[str, Any]]:
    """``(policy, schedule)`` of every finished search: ``tuned_phi_<phi>`` and
    ``tuned_mixture``."""
    found = []
    for phi in (*conditions(), None):
        where = condition_dir(Path(out), phi)
        if (schedule := best_schedule(where)) is not None:
            found.append((f"tuned_{where.name}", schedule))
    return found


def reference_schedules() -> list[tuple[str, str, Any]]:
    """``(policy, family, schedule)`` of the untuned references: the push, the paper's sinusoid."""
    from undulate_env.schedules import Schedule

    return [("constant_push", "constant", Schedule.constant_push()),
            ("sinusoid_100", "sinusoid", Schedule.paper_sinusoid(100.0))]  # fmt: skip


def row_force(row: Mapping[str, Any]) -> float:
    """The drive force F0 (N) an episode row was played at (the task's when not recorded)."""
    value = row.get("F0", "")
    return TASK_F0 if value in ("", None) else float(value)


def row_key(row: Mapping[str, Any]) -> tuple[str, ...]:
    """An episode row's key: (policy, packing fraction, F0, packing)."""
    return (str(row["policy"]), f"{float(row['packing_fraction']):g}", f"{row_force(row):g}",
            str(int(row["packing"])))  # fmt: skip


def evaluate(out: str | Path, *, packings: Sequence[int] = VALIDATION,
             csv: str | Path = EPISODES_CSV, verbose: bool = True,
             phis: Sequence[float] | None = None,
             forces: Sequence[float] | None = None) -> int:  # fmt: skip
    """Replay the tuned and reference schedules under each packing fraction (``phis``, default
    the task's) and drive force (``forces``, N; default the task's F0) on ``packings``; rows
    appended to ``csv`` (resumed by key). Returns the number of new rows."""
    entries = [(p, "schedule", s, play_schedule) for p, s in tuned_schedules(out)]
    entries += [(p, f, s, play_schedule) for p, f, s in reference_schedules()]
    media = [{"packing_fraction": float(p)} for p in (conditions() if phis is None else phis)]
    if forces is not None:
        media = [{**m, "F0": float(f)} for m in media for f in forces]
    return replay(entries, media, packings=packings, csv=csv, verbose=verbose)


def refuse_test_packings(packings: Sequence[int]) -> None:
    """A ValueError if ``packings`` holds a test packing (100-163 are never played here)."""
    if any(int(k) >= 100 for k in packings):
        raise ValueError("packings: 100-163 are the test packings; validation is 8-23")


def replay(entries: Sequence[tuple[str, str, Any, Callable]], media: Sequence[Mapping[str, Any]],
           *, packings: Sequence[int] = VALIDATION, csv: str | Path = EPISODES_CSV,
           verbose: bool = True) -> int:  # fmt: skip
    """Play every ``(policy, family, player, play)`` of ``entries`` in every medium (the v1
    keywords of one, with its ``packing_fraction`` and optionally ``F0``) on the ``packings`` it
    has not played yet
    in ``csv`` (``play(player, packings, env_kwargs)`` gives the episode summaries); one row
    per episode, appended atomically. The test packings are refused. Returns the number of
    new rows."""
    refuse_test_packings(packings)
    have = {row_key(r) for r in read_rows(csv)}
    new = 0
    for medium in media:
        phi = float(medium["packing_fraction"])
        force = f"{float(medium.get('F0', TASK_F0)):g}"
        for policy, family, player, play in entries:
            todo = [int(k) for k in packings if row_key(
                {"policy": policy, "packing_fraction": phi, "F0": medium.get("F0", ""),
                 "packing": k}) not in have]  # fmt: skip
            if not todo:
                continue
            rows = [{**episode_row(policy, family, player, s), "packing_fraction": phi}
                    for s in play(player, todo, dict(medium))]  # fmt: skip
            append_rows(csv, rows, FIELDS, row_key)
            new += len(rows)
            if verbose:
                mean = float(np.mean([r["return"] for r in rows]))
                print(f"phi {phi:g} F0 {force} {policy}: {len(rows)} episodes, mean return "
                      f"{mean:.4f}", flush=True)  # fmt: skip
    return new


# ------------------------------------------------------------------------------ report
FIGURE = ROOT / "docs" / "figures" / "unknown_medium_headroom.png"


def _condition(row: Mapping[str, Any], key: str) -> float:
    return row_force(row) if key == "F0" else float(row[key])


def _returns(rows: Sequence[Mapping[str, Any]], policy: str, value: float,
             key: str = "packing_fraction") -> dict[int, float]:  # fmt: skip
    return {int(r["packing"]): float(r["return"]) for r in rows
            if r["policy"] == policy and math.isclose(_condition(r, key), value)}


def paired_gain(rows: Sequence[Mapping[str, Any]], a: Sequence[tuple[str, float]],
                b: Sequence[tuple[str, float]],
                key: str = "packing_fraction") -> tuple[float, float, int]:  # fmt: skip
    """``(mean, half-width, n)`` of the paired difference of ``a``'s returns minus ``b``'s:
    ``a[i] = (policy, condition)`` (the row's ``key``: the packing fraction, or ``"F0"``) is
    compared with ``b[i]`` on the packings both played, and the pairs of every i pooled (the
    units are the (condition, packing) episodes)."""
    diffs = []
    for (pa, va), (pb, vb) in zip(a, b, strict=True):
        ra, rb = _returns(rows, pa, va, key), _returns(rows, pb, vb, key)
        diffs += [ra[k] - rb[k] for k in sorted(set(ra) & set(rb))]
    return mean_ci(diffs)


def gain_over_robust(rows: Sequence[Mapping[str, Any]], policy: str | Callable[[float], str],
                     phis: Sequence[float] | None = None, *, key: str = "packing_fraction",
                     robust: str = ROBUST) -> dict[str, tuple[float, float, int]]:  # fmt: skip
    """``{condition: (mean, 95% t half-width, pairs)}`` of the paired gain of ``policy`` (a
    name, or the name of the policy played at each condition) over the robust open loop
    (``robust``), per condition (``phis``: values of the rows' ``key``, default the task's
    packing fractions; keys like ``"0.79"``) and ``"pooled"``."""
    phis = conditions() if phis is None else phis
    name = policy if callable(policy) else (lambda _phi: policy)
    out = {f"{p:g}": paired_gain(rows, [(name(p), p)], [(robust, p)], key) for p in phis}
    out["pooled"] = paired_gain(rows, [(name(p), p) for p in phis], [(robust, p) for p in phis],
                                key)  # fmt: skip
    return out


def headroom(rows: Sequence[Mapping[str, Any]], phis: Sequence[float]) -> list[dict[str, Any]]:
    """Per medium and pooled: the gain of the schedule tuned for the medium (a clairvoyant
    open loop) over the one tuned on the mixture (the robust open loop)."""
    gains = gain_over_robust(rows, lambda phi: f"tuned_phi_{phi:g}", phis)
    pooled = gains.pop("pooled")
    out = [{"medium": f"phi = {k}", "gain": m, "half": h, "n": n}
           for k, (m, h, n) in gains.items()]  # fmt: skip
    m, h, n = pooled
    return [*out, {"medium": "mixture (pooled)", "gain": m, "half": h, "n": n}]


def _at(rows: Sequence[Mapping[str, Any]], value: float, key: str) -> list[Mapping[str, Any]]:
    return [r for r in rows if math.isclose(_condition(r, key), value)]


def returns_table(rows: Sequence[Mapping[str, Any]], values: Sequence[float],
                  key: str = "packing_fraction") -> list[str]:  # fmt: skip
    """Table rows, one per policy: its schedule and, per condition (``values`` of the rows'
    ``key``), the mean return ± 95% CI (mean velocity, mm/s)."""
    lines = []
    for pol in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == pol]
        cells = []
        for value in values:
            sel = _at(mine, value, key)
            m, h, n = mean_ci([float(r["return"]) for r in sel])
            v = mean_ci([1e3 * float(r["mean_velocity"]) for r in sel])[0]
            cells.append("-" if n == 0 else f"{m:.3f} ± {h:.3f} ({v:.1f})")
        lines.append(f"| `{pol}` | {_schedule_label(mine[0])} | " + " | ".join(cells) + " |")
    return lines


def gains_table(rows: Sequence[Mapping[str, Any]], values: Sequence[float],
                key: str = "packing_fraction", robust: str = ROBUST) -> list[str]:  # fmt: skip
    """Table rows, one per policy: per condition, the mean return ± 95% CI and the paired gain
    over ``robust`` (blank for ``robust`` itself)."""
    lines = []
    for pol in dict.fromkeys(r["policy"] for r in rows):
        gains = gain_over_robust(rows, pol, values, key=key, robust=robust)
        cells = []
        for value in values:
            m, h, n = mean_ci([float(r["return"]) for r in _at(rows, value, key)
                               if r["policy"] == pol])  # fmt: skip
            g = gains[f"{value:g}"]
            cells += ["-" if n == 0 else f"{m:.3f} ± {h:.3f}",
                      "" if pol == robust or g[2] == 0 else pm(g[0], g[1])]
        lines.append(f"| `{pol}` | " + " | ".join(cells) + " |")
    return lines


def pm(m: float, h: float, digits: int = 3) -> str:
    if not math.isfinite(m):
        return "-"
    return f"{m:+.{digits}f} ± {h:.{digits}f}" if math.isfinite(h) else f"{m:+.{digits}f}"


def report(csv: str | Path = EPISODES_CSV, out_md: str | Path = REPORT_MD,
           search_dir: str | Path = SEARCH_DIR,
           figure: str | Path | None = None) -> str:  # fmt: skip
    """Write the headroom report (Markdown with its figure) from the episodes CSV and the
    searches' best trials; return the Markdown. The figure goes to ``figures/`` beside the
    report unless ``figure`` is given (a report written elsewhere leaves the committed one)."""
    import json

    from ..common.figures import subplots

    if figure is None:
        figure = Path(out_md).parent / "figures" / FIGURE.name
    rows = read_rows(csv)
    if not rows:
        raise ValueError(f"{csv}: no episodes; run `python -m agents.rl.medium_headroom "
                         "evaluate` first")  # fmt: skip
    phis = conditions()
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    lines = ["# The unknown-medium task: what knowing the medium is worth to an open loop", ""]
    lines += [
        f"`{TASK_ID}` plays `GranularIntruder-v1` in a medium drawn per episode from the packing "
        f"fractions {', '.join(f'{p:g}' for p in phis)} (small preset, a reduced domain), and the "
        "policy is not told which. Each schedule below was found by the same CMA-ES search of "
        "the open-loop family (waveform, ω, swing, bias; `python -m agents.rl.medium_headroom "
        "search`), with the same number of trials, on training packings 0-3: `tuned_phi_<φ>` "
        "for one medium, as if the medium were known, and `tuned_mixture` on all three (each of "
        "its trials plays every training packing in every medium and scores the mean). The "
        "table replays them, with the constant push and the paper's sinusoid at 100 rad/s, on "
        "validation packings (never the test packings 100-163). Returns are the episode's "
        "progress per energy; intervals are 95% Student t over packings.", "",
        "## Headroom of a medium-aware open loop", "",
        "The gain of the schedule tuned for the episode's medium over the robust schedule tuned "
        "on the mixture, paired per packing. This is what an open loop that knew the medium "
        "would gain; a closed loop must infer the medium from what it senses to approach it.",
        "", "| medium | gain over `tuned_mixture` | pairs |", "|---|---|---|",
    ]
    for h in headroom(rows, phis):
        lines.append(f"| {h['medium']} | {pm(h['gain'], h['half'])} | {h['n']} |")
    lines += bars_section(rows, Path(search_dir))
    lines += _band_probe_section(Path(out_md).parent / BAND_PROBE_CSV.name)
    lines += ["", "## Every schedule in every medium", "",
              "Mean validation return ± 95% CI (mean velocity, mm/s).", "",
              "| policy | schedule | " + " | ".join(f"φ = {p:g}" for p in phis) + " |",
              "|---|---|" + "---|" * len(phis)]  # fmt: skip
    lines += returns_table(rows, phis)
    lines += ["", "## The searches", "",
              "Each search is resumable and can be extended: `python -m agents.rl.medium_headroom "
              "search --out docs/unknown_medium_search --trials N` continues the same CMA-ES "
              "studies. A search's best "
              "trial is picked on 4 training packings, so its training return is biased upward; "
              "with this budget the pick is noisy, which is why the schedule tuned at 0.805 can "
              "score below the mixture's there.", "",
              "| search | trials | episodes | best trial | schedule | training return |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for phi in (*phis, None):
        f = condition_dir(Path(search_dir), phi) / "best.json"
        if f.is_file():
            best = json.loads(f.read_text())
            sched = trial_schedule(best["params"])
            trials = read_rows(f.parent / "trials.csv")
            n_trials = len({r["trial"] for r in trials})
            lines.append(f"| {f.parent.name} | {n_trials} | {len(trials)} | {best['number']} | "
                         f"{sched.label()} | {best['value']:.4f} |")  # fmt: skip
    fig, ax = subplots(figsize=(7.5, 3.6))
    width = 0.8 / max(1, len(policies))
    for i, pol in enumerate(policies):
        ms, hs = [], []
        for phi in phis:
            m, h, _ = mean_ci([float(r["return"]) for r in rows if r["policy"] == pol
                               and math.isclose(float(r["packing_fraction"]), phi)])  # fmt: skip
            ms.append(m)
            hs.append(h if math.isfinite(h) else 0.0)
        xs = np.arange(len(phis)) + (i - 0.5 * (len(policies) - 1)) * width
        ax.bar(xs, ms, width, yerr=hs, capsize=2, label=pol)
    ax.set_xticks(np.arange(len(phis)), [f"φ = {p:g}" for p in phis])
    ax.set_ylabel("validation return (progress per energy)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    Path(figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=110)
    rel = Path(figure).relative_to(Path(out_md).parent) if Path(figure).is_relative_to(
        Path(out_md).parent) else Path(figure)
    lines += ["", f"![returns by medium]({rel.as_posix()})", ""]
    text = "\n".join(lines) + "\n"
    from dem_core.support.files import write_text_atomic

    write_text_atomic(out_md, text)
    return text


def bars_section(rows: Sequence[Mapping[str, Any]], search_dir: Path,
                  task: str = "unknown_medium") -> list[str]:  # fmt: skip
    """The further bars (:mod:`agents.rl.medium_bars`) of ``task`` against its robust schedule
    (``search_dir``: where the robust search and the bars' searches live)."""
    import json

    from .medium_bars import BARS, TASKS, task_values

    present = [b for b in BARS if any(r["policy"] == b for r in rows)]
    if not present:
        return []
    t = TASKS[task]
    values = task_values(task)
    unit, column, flag = (("force", "F0 = {:g} N", " --task unknown_force") if t.key == "F0"
                          else ("medium", "φ = {:g}", ""))  # fmt: skip
    wave = next((r.get("waveform") for r in rows if r["policy"] == t.robust), "") or "triangle"
    lines = ["", "## Bars a learner must clear", "",
             "Further families, each tuned by the same CMA-ES search on the mixture (training "
             f"packings 0-3 in every {unit}) with as many trials as the robust schedule's, "
             f"started from the robust schedule (`python -m agents.rl.medium_bars{flag}`): "
             "`harmonics`, a wider open loop (a bias and three harmonics of one frequency, seven "
             f"parameters); `feedback_rule`, a closed loop with six gains (the {wave} wave with "
             "a swing boost when the intruder's observed speed falls below a threshold and a "
             "steer by the load imbalance between its two flanks; with zero gains it is the open "
             "loop); and `feedback_gains`, the rule's three feedback gains alone on the robust "
             "schedule itself (the search's first trial, so its best is never below the start on "
             "the training packings). CMA-ES samples around its start, not at it, so the first "
             "two searches need not recover the robust schedule's training return "
             f"({_robust_training(search_dir)}). The gain is paired per {unit} and packing with "
             f"`{t.robust}`.", "",
             f"| bar | gain over `{t.robust}`, pooled | " +
             " | ".join(column.format(v) for v in values) + " | pairs | search |",
             "|---|---|" + "---|" * len(values) + "---|---|"]  # fmt: skip
    for bar in present:
        g = gain_over_robust(rows, bar, values, key=t.key, robust=t.robust)
        m, h, n = g.pop("pooled")
        best = search_dir / bar / "best.json"
        found = ""
        if best.is_file():
            b = json.loads(best.read_text())
            n_trials = len({r["trial"] for r in read_rows(best.parent / "trials.csv")})
            found = f"{n_trials} trials, best {b['number']} ({b['value']:.4f} training)"
        lines.append(f"| `{bar}` | {pm(m, h)} | " + " | ".join(pm(*v[:2]) for v in g.values())
                     + f" | {n} | {found} |")  # fmt: skip
    return lines


def _band_probe_section(path: Path) -> list[str]:
    """The schedules replayed in media outside the task's: would a wider band add headroom?"""
    rows = read_rows(path)
    if not rows:
        return []
    phis = sorted({float(r["packing_fraction"]) for r in rows})
    lines = ["", "## A wider band? The same schedules in other media", "",
             "Every schedule above replayed at packing fractions outside the task's "
             f"({', '.join(f'{p:g}' for p in phis)}; `python -m agents.rl.medium_headroom "
             "evaluate --phis ...`, rows in `docs/unknown_medium_band_probe_episodes.csv`), "
             "paired with `tuned_mixture` per packing. No schedule was tuned in these media, so "
             "the best gain here is a lower bound on what widening the band would add to the "
             "headroom.", "",
             "| policy | " + " | ".join(f"φ = {p:g}: return | gain" for p in phis) + " |",
             "|---|" + "---|---|" * len(phis)]  # fmt: skip
    return lines + gains_table(rows, phis)


def _robust_training(search_dir: Path) -> str:
    import json

    f = condition_dir(search_dir, None) / "best.json"
    return f"{json.loads(f.read_text())['value']:.4f}" if f.is_file() else "not found"


def _schedule_label(row: Mapping[str, Any]) -> str:
    if row.get("family") == "constant":
        return "constant push"
    if row.get("family") in ("feedback_rule", "feedback_gains"):
        return (f"closed-loop rule on a {row['waveform']}, ω = {float(row['omega']):.0f} rad/s, "
                f"A = {float(row['amplitude_deg']):.1f}° (+ boost), "
                f"bias = {float(row['bias_deg']):.1f}°")  # fmt: skip
    if row.get("family") == "harmonics":
        # the rows carry the first harmonic only; the second and third are often the larger
        return (f"bias and 3 harmonics of ω = {float(row['omega']):.0f} rad/s, "
                f"bias = {float(row['bias_deg']):.1f}° (amplitudes: its search's best.json)")
    amp, bias = float(row["amplitude_deg"]), float(row["bias_deg"])
    return f"{row['waveform']}, ω = {float(row['omega']):.0f} rad/s, A = {amp:.1f}°, " \
           f"bias = {bias:.1f}°"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.rl.medium_headroom",
                                description=__doc__.split("\n\n")[0])  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("search", help="the CMA-ES searches (per packing fraction, mixture)")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--trials", type=int, default=40)
    s.add_argument("--packings", type=int, nargs="+", default=list(TRAIN_PACKINGS))
    s.add_argument("--seed", type=int, default=0)
    e = sub.add_parser("evaluate", help="replay the schedules on validation packings")
    e.add_argument("--out", type=Path, required=True)
    e.add_argument("--packings", type=int, nargs="+", default=list(VALIDATION))
    e.add_argument("--csv", type=Path, default=EPISODES_CSV)
    e.add_argument("--phis", type=float, nargs="+", default=None,
                   help="packing fractions to play (default: the task's)")
    e.add_argument("--F0", type=float, nargs="+", default=None, dest="forces",
                   help="drive forces to play, N (default: the task's)")
    r = sub.add_parser("report", help="write the headroom report from the episodes CSV")
    r.add_argument("--csv", type=Path, default=EPISODES_CSV)
    r.add_argument("--out", type=Path, default=REPORT_MD)
    r.add_argument("--search", type=Path, default=SEARCH_DIR)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "search":
        best = search(args.out, trials=args.trials, packings=args.packings, seed=args.seed)
        for name, res in best.items():
            print(f"{name}: trial {res['number']} mean training return {res['value']:.4f}")
        return 0
    if args.command == "evaluate":  # a test packing or a bad value: one line, exit 2
        from ..common.cli_args import run_with_one_line_errors

        def run() -> int:
            evaluate(args.out, packings=args.packings, csv=args.csv, phis=args.phis,
                     forces=args.forces)  # fmt: skip
            return 0

        return run_with_one_line_errors("python -m agents.rl.medium_headroom evaluate", run)
    from ..common.cli_args import run_report

    return run_report("python -m agents.rl.medium_headroom report", args.out, REPORT_MD,
                      [(args.csv, EPISODES_CSV)], lambda: report(args.csv, args.out, args.search))


if __name__ == "__main__":
    sys.exit(main())

