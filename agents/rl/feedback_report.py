"""``docs/feedback_value.md``: the oracle's paired gain over the bar, its controls and cost, and
the dither probe's information test (:mod:`agents.rl.feedback_stats`), from the CSVs of
:mod:`agents.rl.feedback_value`; the sections on the tasks with a hidden medium or force come
from :mod:`agents.rl.feedback_tasks`.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.support.files import write_text_atomic

from ..common.stats import mean_ci
from .feedback_stats import (
    RIDGE_ALPHA,
    decision_arrays,
    information_test,
    pick_test,
    probe_arrays,
)

BAR = "tuned_best"
#: The gain on v1 below which training should move to a task with more headroom.
DECISION_GAIN = 0.02


def read_csv(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# ------------------------------------------------------------------------------ paired gains
def paired_gains(rows: Sequence[Mapping[str, str]], policy: str,
                 reference: str = BAR) -> dict[int, float]:  # fmt: skip
    """Per packing, return of ``policy`` minus that of ``reference`` (packings with both)."""
    by = {(r["policy"], int(r["packing"])): float(r["return"]) for r in rows}
    return {p: v - by[(reference, p)] for (name, p), v in sorted(by.items())
            if name == policy and (reference, p) in by}  # fmt: skip


# ------------------------------------------------------------------------------ report
def fmt_ci(m: float, half: float, nd: int = 3) -> str:
    if not math.isfinite(half):
        return f"{m:+.{nd}f}"
    return f"{m:+.{nd}f} ± {half:.{nd}f}"


def _task_section(docs: Path, task: str) -> list[str]:
    """The section of ``task`` (:func:`agents.rl.feedback_tasks.task_section`)."""
    from .feedback_tasks import task_section

    return task_section(docs, task)


def pm_text(m: float, h: float) -> str:
    return f"{m:+.3f} ± {h:.3f}"


def write_report(episodes_csv: str | os.PathLike[str], probes_csv: str | os.PathLike[str],
                 md: str | os.PathLike[str],
                 decisions_csv: str | os.PathLike[str] | None = None) -> str:  # fmt: skip
    """Write the report; returns its text."""
    from .feedback_tasks import TASK_SECTIONS, task_costs

    rows = read_csv(episodes_csv)
    probes = read_csv(probes_csv) if Path(probes_csv).exists() else []
    decisions = read_csv(decisions_csv) if decisions_csv and Path(decisions_csv).exists() else []
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    bar = {int(r["packing"]): r for r in rows if r["policy"] == BAR}
    if not bar:
        raise ValueError(f"{episodes_csv}: no {BAR} rows")
    oracles = [p for p in policies if p.startswith(("oracle", "random", "fixed"))]
    probe_eps = [r for r in rows if r["policy"] == "dither_probe"]
    first = rows[0]
    lines = ["# The value of feedback on GranularIntruder-v1", ""]
    n_bar = len(bar)
    packs = sorted(bar)
    lines += [
        "How much could a controller that reacts within an episode gain over the best open-loop",
        "schedule? This page measures an upper bound (a clairvoyant oracle that simulates the",
        "future before each choice) and a test of whether what a policy observes predicts which",
        "correction helps.",
        "",
        *wrap_text(
            f"**Domain.** `{first['env_id']}` with its keyword defaults: the **small preset** "
            "(a reduced 120 mm x 80 mm box at φ = 0.80, about 490 grains, not the paper's "
            f"400 mm box), basal rule `{first['basal_rule']}`, episodes of "
            f"{first['elapsed_steps']} control intervals of 2 ms (0.5 s, the time cap) after the "
            f"task's 0.2 s warm-up, on {n_bar} validation packings ({packs[0]}-{packs[-1]}; the "
            "test packings are never used here). The score is the episode's return, its "
            "progress per energy F0 Δx / (W+ + P0 T). The bar is the leaderboard's `tuned_best` "
            "(a triangle wave, `docs/leaderboard_search/best.json`), played in `\"angle\"` mode. "
            "All runs use one thread (`NUMBA_NUM_THREADS=1`).", ""),
        "",
        "## The oracle",
        "",
        "`agents.rl.oracle.oracle_episode` plays the bar and, every *h* control intervals, copies",
        "the whole episode (the DEM state and the env's bookkeeping), plays each of *K* candidate",
        "corrections of the bar on its own copy for the next *h* intervals, and keeps the copy",
        "whose running ratio R_t = F0 (x_t - x_0) / (W+_t + P0 t), the episode's return so far, is",
        "the highest (the bar itself is candidate 0 and wins ties; the last horizon is cut at the",
        "time cap, where R is the return). A correction adds a bias to the schedule's and",
        "multiplies its swing, with its phase and ω unchanged, held over the horizon. The kept",
        "copy *is* the episode, so the oracle simulates K env steps per real one; it is",
        "deterministic (the first maximum of deterministic simulations). Candidates:",
        "",
    ]  # fmt: skip
    present = set(policies)
    for names, text in POLICY_TEXT:
        shown = [n for n in names if n in present]
        if shown:
            lines += wrap_text("* " + ", ".join(f"`{n}`" for n in shown) + ": " + text, "  ")
    lines += [
        "",
        "A policy cannot see the future, so an oracle's gain bounds from above what its",
        "corrections can earn by reacting; the null controls say how much of that bound is the",
        "pick of chaos.",
        "",
        "| policy | packings | return (mean ± 95% t) | gain over the bar (paired) "
        "| gain over its null control (paired) | env steps simulated per step | s per episode "
        "| corrections kept (% of decisions, in candidate order) |",
        "|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    summary: dict[str, dict[str, Any]] = {}
    for p in [BAR, *oracles]:
        rs = [r for r in rows if r["policy"] == p]
        m, h, n = mean_ci([float(r["return"]) for r in rs])
        g = paired_gains(rows, p) if p != BAR else {}
        gm, gh, gn = mean_ci(list(g.values())) if g else (float("nan"),) * 3
        null = null_of(p)
        gnull = (paired_gains(rows, p, null) if p.startswith("oracle") and null != p
                 else {})  # fmt: skip
        nm, nh, nn = mean_ci(list(gnull.values())) if gnull else (float("nan"),) * 3
        cost = np.mean([float(r["sim_steps_per_step"]) for r in rs])
        wall = np.mean([float(r["wall_s"]) for r in rs])
        counts = np.sum([[int(c) for c in r["chosen_counts"].split()] for r in rs], axis=0)
        summary[p] = {"gain": (gm, gh, int(gn) if g else 0),
                      "net": (nm, nh, int(nn) if gnull else 0), "null": null,
                      "kept": counts, "corrections": rs[0]["corrections"].split()}  # fmt: skip
        kept = ("" if p == BAR or counts.sum() == 0 else
                " / ".join(f"{100 * c / max(counts.sum(), 1):.0f}" for c in counts))  # fmt: skip
        lines.append(
            f"| `{p}` | {n} | {m:.3f} ± {h:.3f} | "
            f"{'' if p == BAR else fmt_ci(gm, gh)} | "
            f"{'' if not gnull else fmt_ci(nm, nh)} | {cost:.1f} | {wall:.0f} | {kept} |"
        )  # fmt: skip
    lines += [""]
    fig = Path(md).parent / "figures" / "feedback_value_gains.png"
    if gains_figure(rows, [p for p in oracles if p in summary and summary[p]["gain"][2]], fig):
        rel = os.path.relpath(fig, Path(md).parent)
        lines += [f"![Paired gain over the bar per packing]({rel})", "",
                  "*Each policy's return minus the bar's, per packing (grey dots), with the "
                  "mean and its 95% t interval (oracles blue, controls orange); the dashed line "
                  f"is the gain of {DECISION_GAIN} a learner would have to show.*",
                  ""]  # fmt: skip
    lines += _per_packing_table(rows, [BAR, *oracles])
    # the bar's row against the leaderboard's
    lb = ROOT_DOCS / "leaderboard_episodes.csv"
    if lb.exists():
        ref = {int(r["packing"]): float(r["return"]) for r in read_csv(lb)
               if r["policy"] == BAR}  # fmt: skip
        common = [p for p in packs if p in ref]
        if common:
            dev = max(abs(float(bar[p]["return"]) - ref[p]) for p in common)
            lines += ["", f"The bar's episodes here (the single env, stepped on copies) and the "
                      f"leaderboard's `{BAR}` rows (the batched vector env) differ by at most "
                      f"{dev:.1e} in return on the {len(common)} packings they share."]  # fmt: skip
    findings: dict[str, Any] = {}
    lines += ["", "## Could a policy have made the oracle's choices?", ""]
    lines += decision_section(decisions, [p for p in oracles if p.startswith("oracle")],
                               findings)  # fmt: skip
    lines += ["", "## The information test: small dithers", ""]
    lines += information_section(probes, findings)
    lines += probe_check(rows)
    lines += ["", "## What it means", ""]
    lines += _meaning(summary, findings)
    for task in TASK_SECTIONS:
        lines += _task_section(Path(md).parent, task)
    steps = np.array([float(r["sim_steps"]) for r in rows])
    rate = float(np.median([float(r["wall_s"]) / float(r["sim_steps"]) for r in rows]))
    total_s = float(steps.sum()) * rate
    probe_s = sum(float(r["sim_steps"]) for r in probe_eps) * rate
    lines += [
        "", "## Cost and how to regenerate", "",
        f"The episodes here simulated {int(steps.sum()):,} env steps in all, at a median "
        f"{1000 * rate:.0f} s per 1000 env steps (one thread, on a shared 2-core machine): "
        f"about {total_s / 3600:.1f} core-hours, the dither probe {probe_s / 3600:.1f} of them. "
        "Each episode is a JSON file written atomically, so a killed run resumes where it "
        "stopped:",
        "",
        "    NUMBA_NUM_THREADS=1 python -m agents.rl.feedback_value run --out runs/feedback_value",
        "    python -m agents.rl.feedback_value collect --out runs/feedback_value",
        "    python -m agents.rl.feedback_value report",
        "",
        "One row per episode: `docs/feedback_value_episodes.csv` (policy, packing, return, "
        "velocity, energies, horizon, candidates, how often each was kept, env steps simulated, "
        "seconds); one row per probe: `docs/feedback_value_probes.csv` (the observation at the "
        "branch point, the schedule's phase, the running ratios of the bar and of each dither "
        "after 5 and 10 intervals); one row per oracle decision: "
        "`docs/feedback_value_decisions.csv` (the observation, the phase, every candidate's "
        "running ratio at the horizon's end, the one kept).",
    ]  # fmt: skip
    for task in TASK_SECTIONS:
        lines += task_costs(Path(md).parent, task)
    lines += [""]
    text = "\n".join(lines)
    write_text_atomic(md, text)
    return text


ROOT_DOCS = Path(__file__).resolve().parents[2] / "docs"


def _per_packing_table(rows: Sequence[Mapping[str, str]], policies: Sequence[str]) -> list[str]:
    by = {(r["policy"], int(r["packing"])): float(r["return"]) for r in rows}
    packs = sorted({p for (n, p) in by if n == BAR})
    head = "| packing | " + " | ".join(f"`{p}`" for p in policies) + " |"
    out = ["Per packing (returns):", "", head, "|---" * (len(policies) + 1) + "|"]
    for k in packs:
        cells = [f"{by[(p, k)]:.3f}" if (p, k) in by else "" for p in policies]
        out.append(f"| {k} | " + " | ".join(cells) + " |")
    return out


#: What each policy is (shown for the policies in the table).
POLICY_TEXT = (
    (("oracle_h8_k5",),
     "greedy over the next 8 intervals (16 ms; the bar's period is 8.4 intervals); "
     "candidates: the bar, bias ± 15°, swing x 1.5 and x 0.5. Cost: K = 5 env steps "
     "simulated per real one."),
    (("oracle_h25_k5",), "the same, greedy over the next 25 intervals (50 ms)."),
    (("oracle_h8_k9",),
     "the same over 8 intervals with nine candidates: the bar, bias ± 15° and ± 30°, swing "
     "x 1.5, x 0.5, x 2 (clipped to 90°) and x 0 (a push along the bias)."),
    (("oracle_r50_k3",),
     "not greedy. Every 50 intervals each of three candidates (the bar, swing x 1.5, swing "
     "x 0.5) is held for 50 intervals and then the bar plays to the time cap; the candidate "
     "with the highest *final return* is kept (a rollout of the bar). The bar's own "
     "continuation is candidate 0 of the next decision, so the kept return never falls from "
     "one decision to the next, and the episode's return is at least the bar's on every "
     "packing. Cost: K x (the intervals left) per decision, 9 env steps per real one."),
    (("oracle_null_h8_k5", "oracle_null_r50_k3"),
     "the same rules, with the bar and biases of ± 1e-5 (and ± 2e-5) rad as candidates, "
     "physically the same schedule. Chaos makes each copy a different future (a one-ulp "
     "change of an action changes a return by about 1%, `docs/leaderboard.md`), so these "
     "oracles gain what picking the luckiest of K futures gives with no real choice at all: "
     "a part of any oracle's gain that no policy can get."),
    (("random_h8_k5",),
     "a control without a choice: one of the five candidates of `oracle_h8_k5` drawn at "
     "random every 8 intervals (seeded by the packing), nothing else simulated; what the "
     "corrections do when nobody chooses."),
    (("fixed_swing_x0.5", "fixed_swing_x1.5"),
     "open-loop controls: the bar with its swing halved (or increased by half) for the whole "
     "episode, the schedule a greedy oracle drifts to if it keeps one candidate."),
)


def wrap_text(text: str, indent: str) -> list[str]:
    import textwrap

    return textwrap.wrap(text, 92, subsequent_indent=indent, break_on_hyphens=False)


def gains_figure(rows: Sequence[Mapping[str, str]], policies: Sequence[str],
                 path: str | os.PathLike[str]) -> bool:  # fmt: skip
    """A dot plot of the paired gains over the bar (per packing, mean and 95% t interval);
    False when there is nothing to plot."""
    if not policies:
        return False
    from ..common.figures import subplots

    fig, ax = subplots(figsize=(7.0, 0.45 * len(policies) + 1.2))
    for i, p in enumerate(policies):
        g = np.array(list(paired_gains(rows, p).values()))
        m, h, _ = mean_ci(list(g))
        ax.plot(g, np.full(len(g), i) + np.linspace(-0.15, 0.15, len(g)), "o", ms=3,
                color="0.55")  # fmt: skip
        ax.errorbar([m], [i], xerr=[[h if math.isfinite(h) else 0.0]] * 2, fmt="s",
                    color="C0" if p.startswith("oracle") else "C1", capsize=3)  # fmt: skip
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axvline(DECISION_GAIN, color="C3", lw=0.8, ls="--")
    ax.set_yticks(range(len(policies)), policies)
    ax.invert_yaxis()
    ax.set_xlabel("return minus the bar's (tuned_best), same packing")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def null_of(policy: str) -> str:
    """The null control of an oracle: the same decision rule, candidates that are the bar."""
    return "oracle_null_r50_k3" if "_r50" in policy else "oracle_null_h8_k5"


def probe_check(rows: Sequence[Mapping[str, str]]) -> list[str]:
    """That the dither probe's episodes (in the episodes ``rows``) are the bar's own, and its
    cost (nothing without the probe's episodes)."""
    bar = {int(r["packing"]): r for r in rows if r["policy"] == BAR}
    probe_eps = [r for r in rows if r["policy"] == "dither_probe"]
    both = [int(r["packing"]) for r in probe_eps if int(r["packing"]) in bar]
    if not both:
        return []
    dev = max(abs(float(r["return"]) - float(bar[int(r["packing"])]["return"]))
              for r in probe_eps if int(r["packing"]) in bar)  # fmt: skip
    return ["", f"The probed episodes are the bar's own: their returns differ from "
            f"`{BAR}`'s by at most {dev:.1e} on the {len(both)} packings of both "
            f"(cost: {np.mean([float(r['sim_steps_per_step']) for r in probe_eps]):.1f} "
            "env steps simulated per real one)."]  # fmt: skip


def information_section(probes: Sequence[Mapping[str, str]], findings: dict[str, Any],
                         intro: Sequence[str] | None = None) -> list[str]:  # fmt: skip
    """The dither probe's table and what the observation adds; ``intro``: the lines before the
    table (None: the method, in full)."""
    if not probes:
        return ["(no probe rows yet)"]
    n_pack = len({r["packing"] for r in probes})
    method = [
        "`agents.rl.oracle.dither_episode` plays the bar and every 10 control intervals branches",
        "two antithetic pairs of small corrections: bias ± 5° and swing x (1 ± 0.15), each held",
        "for 10 intervals (about 1.2 periods of the bar). Per probe and direction the outcome is",
        "y = (R+ - R-) E / (F0 d_int), the change of the running ratio R between the + and the -",
        "branch, scaled by the bar's charged energy E then (to first order the change of",
        "progress minus R x energy, in intruder diameters). y is regressed on what a policy",
        "sees at the branch point (the env's 15 observations) by ridge regression (standardised",
        f"features, α = {RIDGE_ALPHA:g}), out of sample: fitted on {n_pack - 1} packings, scored",
        "on the one left out, in turn. The open-loop features (the bar's phase, two harmonics,",
        "and the time) are the control: what they predict, a schedule could exploit without",
        "feedback. Intervals: 95% percentile bootstrap over packings. \"Gain vs coin\" is the",
        "mean y-scaled gain of taking the predicted sign of the dither over choosing it at",
        "random; the clairvoyant pick of the better of +, - and the bar gains the last column's",
        "figure against the same coin.",
    ]  # fmt: skip
    out = [
        *(method if intro is None else intro),
        "",
        "| direction | horizon | probes | model | out-of-sample R² | correlation | signs right "
        "| gain vs coin | clairvoyant vs coin |",
        "|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    added = []
    for dither in ("bias", "swing"):
        for h in (10, 5):
            a = probe_arrays(probes, dither, h)
            if len(a["y"]) < 10:
                continue
            res = information_test(a["obs"], a["open_loop"], a["y"], a["groups"],
                                   a["gain_plus"], a["gain_minus"])  # fmt: skip
            for name, m in res["models"].items():
                lo, hi = m["r2_ci"]
                clo, chi = m["corr_ci"]
                glo, ghi = m["gain_vs_coin_ci"]
                out.append(
                    f"| {dither} | {h} | {res['n']} | {name} | {m['r2']:+.3f} [{lo:+.3f}, "
                    f"{hi:+.3f}] | {m['corr']:+.3f} [{clo:+.3f}, {chi:+.3f}] | "
                    f"{100 * m['sign_right']:.0f}% | {m['gain_vs_coin']:+.4f} [{glo:+.4f}, "
                    f"{ghi:+.4f}] | {res['clairvoyant_vs_coin']:+.4f} |"
                )  # fmt: skip
            lo, hi = res["r2_added_ci"]
            findings.setdefault("dither_added", []).append((dither, h, res["r2_added"], lo, hi))
            findings.setdefault("dither", []).append((dither, h, res, a))
            added.append(f"* {dither}, horizon {h}: the observation adds {res['r2_added']:+.3f} "
                         f"[{lo:+.3f}, {hi:+.3f}] to the open-loop features' out-of-sample R².")
    return [*out, "", "What the observation adds beyond the open-loop features:", "", *added]


def decision_section(decisions: Sequence[Mapping[str, str]], oracles: Sequence[str],
                      findings: dict[str, Any],
                      intro: Sequence[str] | None = None) -> list[str]:  # fmt: skip
    """Could a policy have made the oracle's choices: the table of picks and the candidates'
    R²; ``intro``: the lines before the table (None: the method, in full)."""
    names = [p for p in oracles if any(r["policy"] == p for r in decisions)]
    names = [p for p in names if "null" not in p
             and len({r["packing"] for r in decisions if r["policy"] == p}) >= 3]
    if not names:
        return ["(no oracle with decisions on three packings yet)"]
    method = [
        "At each of its decisions the oracle has simulated every candidate from the same state:",
        "per decision and candidate, its gain over the bar after the horizon,",
        "y = (R_j - R_bar) E / (F0 d_int), with E the charged energy by then (estimated as the",
        "episode's mean power times the time; to first order the candidate's extra progress",
        "minus R times its extra energy, in intruder diameters). A policy that sees only the",
        "observation would pick the candidate of highest *predicted* gain. Below, the mean",
        "realised gain per decision of: the oracle's clairvoyant pick; the best fixed candidate",
        "(an open-loop change of the schedule, chosen on the other packings); and picks by",
        "ridge regressions of each candidate's gain on the open-loop features (the phase, two",
        "harmonics, and the time) or on these plus the env's 15 observations, fitted leaving",
        "the packing out. 95% percentile bootstrap over packings.",
    ]  # fmt: skip
    out = [
        *(method if intro is None else intro),
        "",
        "| oracle | decisions | clairvoyant | best fixed candidate | predicted, open loop "
        "| predicted, observation + open loop | observation's addition |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    r2_lines = []
    for p in names:
        a = decision_arrays(decisions, p)
        feats = {"open loop": a["open_loop"],
                 "observation + open loop": np.column_stack([a["obs"], a["open_loop"]])}
        res = pick_test(a["y"], feats, a["groups"])
        cell = lambda v: f"{v[0]:+.4f} [{v[1][0]:+.4f}, {v[1][1]:+.4f}]"  # noqa: E731
        pk = res["picks"]
        findings.setdefault("pick", {})[p] = res
        out.append(f"| `{p}` | {res['n']} | {cell(pk['clairvoyant'])} | "
                   f"{cell(pk['best fixed candidate'])} | {cell(pk['predicted from open loop'])}"
                   f" | {cell(pk['predicted from observation + open loop'])} | "
                   f"{cell(res['added'])} |")  # fmt: skip
        r2_lines.append(f"* `{p}`: " + "; ".join(
            f"candidate {j + 1}: {a:+.3f} (open loop {b:+.3f})" for j, (a, b) in enumerate(
                zip(res["r2"]["observation + open loop"], res["r2"]["open loop"], strict=True))))
    return [*out, "", "Out-of-sample R² of each candidate's gain on the observation and the "
            "open-loop features (on the open-loop features alone):", "", *r2_lines]


def _meaning(summary: Mapping[str, Mapping[str, Any]], findings: Mapping[str, Any]) -> list[str]:
    real = [p for p, v in summary.items() if p.startswith("oracle") and "null" not in p
            and v["gain"][2] >= 2]  # fmt: skip
    if not real:
        return ["(no oracle with two packings yet)"]
    out: list[str] = []
    best = max(real, key=lambda p: summary[p]["gain"][0])
    m, h, n = summary[best]["gain"]
    out.append(f"* **The bound.** The largest paired gain over the bar is `{best}`'s, "
               f"{m:+.3f} ± {h:.3f} (95% t, {n} packings). " + _against(m, h))  # fmt: skip
    for p in real:
        nm, nh, nn = summary[p]["net"]
        if nn >= 2:
            out.append(f"* **Net of chaos.** `{p}` against its null control "
                       f"`{summary[p]['null']}` (the same rule choosing among copies of the "
                       f"bar): {nm:+.3f} ± {nh:.3f} ({nn} packings). " + _against(nm, nh))
    for p in real:
        counts = np.asarray(summary[p]["kept"], dtype=float)
        res = findings.get("pick", {}).get(p)
        if counts.sum() > 0 and res is not None:
            j = int(np.argmax(counts))
            fm = res["picks"]["best fixed candidate"][0]
            cm = res["picks"]["clairvoyant"][0]
            kept = describe(summary[p]["corrections"][j])
            out.append(f"* **What `{p}` chooses.** It keeps {kept}"
                       f" at {100 * counts[j] / counts.sum():.0f}% of its decisions; per "
                       f"decision, the best fixed candidate (chosen on the other packings) "
                       f"earns {fm:+.4f} of the clairvoyant pick's {cm:+.4f}.")  # fmt: skip
    for p, res in findings.get("pick", {}).items():
        am, (alo, ahi) = res["added"]
        cm = res["picks"]["clairvoyant"][0]
        out.append(f"* **Choosing from the observation** (`{p}`'s decisions): the observation "
                   f"adds {am:+.4f} [{alo:+.4f}, {ahi:+.4f}] per decision to picks from the "
                   f"open-loop features, against {cm:+.4f} for the clairvoyant pick.")
    dith = findings.get("dither_added", [])
    if dith:
        top = max(dith, key=lambda d: d[2])
        out.append(f"* **Small dithers.** The best the observation adds to the open-loop "
                   f"features' out-of-sample R² is {top[2]:+.3f} [{top[3]:+.3f}, "
                   f"{top[4]:+.3f}] ({top[0]}, horizon {top[1]}); "
                   + ("no interval lies above zero: no sign that what the env shows predicts "
                      "which way to correct beyond what the schedule's phase and the time "
                      "predict (the observation holds the drive's direction, cos θ and sin θ, "
                      "so alone it predicts part of what the phase does)."
                      if all(d[3] <= 0 for d in dith) else
                      "an interval lies above zero: the observation predicts part of which way "
                      "to correct beyond the schedule's phase."))  # fmt: skip
    nets = [summary[p]["net"] for p in real if summary[p]["net"][2] >= 2]
    no_info = all(d[3] <= 0 for d in dith) and all(
        r["added"][1][1] <= 1e-4 for r in findings.get("pick", {}).values())
    if nets and all(nm < DECISION_GAIN for nm, _, _ in nets) and no_info:
        head = (f"Every oracle's mean gain over the bar is below {DECISION_GAIN}"
                if m < DECISION_GAIN else
                f"The largest oracle gain, {m:+.3f}, is within {DECISION_GAIN} of what its "
                "null control gains")
        out.append(f"* **So.** {head}; every oracle's gain net of its null control is below "
                   f"{DECISION_GAIN} in the mean, and nothing a policy sees predicts the "
                   "corrections that help. On this task the room for a closed loop over the "
                   "tuned schedule is not distinguishable from the pick of a lucky chaotic "
                   "future, which no policy can make, and a learner is better trained on a "
                   "task where the best gait changes with a condition of the medium that the "
                   "policy can only infer.")
    return out


def describe(label: str) -> str:
    """A correction's label (``b+15deg_s+0``) in words: "the bar", "bias +15°", "swing x 0.5"."""
    b, sw = label.split("_")
    bias, swing = float(b[1:].replace("deg", "")), float(sw[1:])
    parts = []
    if bias != 0.0:
        parts.append(f"bias {bias:+g}°")
    if swing != 0.0:
        parts.append(f"swing x {1 + swing:g}")
    return " and ".join(parts) if parts else "the bar"


def _against(m: float, h: float) -> str:
    """Where a gain's interval lies against the gain a learner would have to show."""
    if m + h < DECISION_GAIN:
        return f"Its whole interval lies below {DECISION_GAIN}."
    if m - h > DECISION_GAIN:
        return f"Its whole interval lies above {DECISION_GAIN}."
    return f"Its interval contains {DECISION_GAIN}."


__all__ = ["paired_gains", "write_report"]
