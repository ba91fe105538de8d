"""The sections of ``docs/feedback_value.md`` (:mod:`agents.rl.feedback_report`) on the tasks
with a hidden condition of the medium: the headroom of knowing it, the oracle against its bar, the
bars of :mod:`agents.rl.medium_bars`; on the unknown-force task the analyses of v1 (could a
policy have made the oracle's choices, the information test of the dither probe), whether the
observation carries the hidden force (:func:`agents.rl.feedback_stats.force_test`), what it
means, and the cost of its runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..common.stats import mean_ci
from .feedback_report import (
    BAR,
    DECISION_GAIN,
    decision_section,
    fmt_ci,
    information_section,
    null_of,
    paired_gains,
    pm_text,
    probe_check,
    read_csv,
    wrap_text,
)
from .feedback_stats import FORCE_FEATURES, RIDGE_ALPHA, cv_r2, force_arrays, force_test

#: The branch points of the force test: intervals into the episode (0: the first observation,
#: after the warm-up under the drawn force).
FORCE_STEPS = (0, 10, 20, 50)

#: The tasks with a section of their own, each: its bars' task (:data:`agents.rl.medium_bars.TASKS`:
#: the robust open loop, the rows' column of the medium, the searches), the section's title and
#: opening (with the headroom's pooled gain, pairs and per-medium gains), its episodes CSVs, and
#: the words that name its medium. ``missing``: what the section says where a part is not
#: measured yet (None: nothing). A task with ``probes_csv`` and ``decisions_csv`` (its dither
#: probe's and its oracle's decisions, beside the report) has the analyses of v1 too and the
#: force test, and its cost and commands (``runs``: the episode files, ``policies``: those run)
#: in the report's last section.
TASK_SECTIONS: dict[str, dict[str, Any]] = {
    "unknown_medium": {
        "title": "On the unknown-medium task",
        "headroom_csv": "unknown_medium_headroom_episodes.csv",
        "oracle_csv": "feedback_value_unknown_medium_episodes.csv", "tuned": "tuned_phi_",
        "label": "phi = {:g}", "unit": "medium", "suffix": "", "in": "in the medium",
        "same": "in the same medium",
        "bar": "the mixture's schedule",
        "intro": "`GranularIntruderUnknownMedium-v0` draws the packing fraction per episode "
                 "(0.79, 0.80, 0.805) without telling the policy, so that an open loop cannot be "
                 "tuned to the medium. Its headroom, measured before any oracle or training: a "
                 "schedule tuned for the episode's medium (as if it were known) gains {pooled} "
                 "over one schedule tuned on the mixture with the same search budget ({n} paired "
                 "validation episodes; per medium: {per}). Details, every schedule in every "
                 "medium and the searches: "
                 "[unknown_medium_headroom.md](unknown_medium_headroom.md).",
        "missing": None,
    },
    "unknown_force": {
        "title": "On the unknown-force task",
        "headroom_csv": "unknown_force_headroom_episodes.csv",
        "oracle_csv": "feedback_value_unknown_force_episodes.csv", "tuned": "tuned_F0_",
        "label": "F0 = {:g} N", "unit": "force", "suffix": " N", "in": "under the force",
        "same": "under the same force",
        "bar": "the schedule tuned on the mixture of forces",
        "intro": "`GranularIntruderUnknownForce-v0` plays φ = 0.80 and draws the drive force F0 "
                 "per episode (0.5, 0.8, 1.5 N) without telling the policy (the observed forces "
                 "are in units of 0.8 N whatever the draw): a robot whose actuator strength varies "
                 "from run to run. Its headroom, measured before any oracle or training: a "
                 "schedule tuned for the episode's force (as if it were known) gains {pooled} over "
                 "one schedule tuned on the mixture of forces with the same search budget ({n} "
                 "paired validation episodes; per force: {per}). Details, every schedule under "
                 "every force and the searches: "
                 "[unknown_force_headroom.md](unknown_force_headroom.md).",
        "probes_csv": "feedback_value_unknown_force_probes.csv",
        "decisions_csv": "feedback_value_unknown_force_decisions.csv",
        "runs": "docs/feedback_value_runs/unknown_force",
        "policies": "tuned_best oracle_r50_k3 oracle_null_r50_k3 dither_probe",
        "missing": {
            "oracle": "**The oracle on this task** is not measured yet (no episode of "
                      "`oracle_r50_k3` in `docs/feedback_value_unknown_force_episodes.csv`: "
                      "`python -m agents.rl.feedback_value run --task unknown_force`, then "
                      "`collect`).",
            "bars": "**The bars of `agents.rl.medium_bars`** (`harmonics`, `feedback_rule`, "
                    "`feedback_gains`) are not measured on this task yet (`python -m "
                    "agents.rl.medium_bars search --task unknown_force --bar ...`, then "
                    "`evaluate`).",
        },
    },
}  # fmt: skip


def task_section(docs: Path, task: str) -> list[str]:
    """The section of ``task`` (a key of :data:`TASK_SECTIONS`): its headroom, the oracle and
    the bars, from the episodes CSVs beside the report (nothing without the headroom study's);
    where the task has them, the analyses of the oracle's decisions and of the dither probe,
    the force test and what they mean."""
    from .medium_bars import TASKS, task_values
    from .medium_headroom import gain_over_robust

    spec, bars = TASK_SECTIONS[task], TASKS[task]
    path = docs / spec["headroom_csv"]
    if not path.exists():
        return []
    rows = read_csv(path)
    values = task_values(task)
    gains = gain_over_robust(rows, lambda v: f"{spec['tuned']}{v:g}", values, key=bars.key,
                             robust=bars.robust)  # fmt: skip
    pm, ph, n = gains.pop("pooled")
    per = "; ".join(f"{spec['label'].format(v)} {pm_text(g[0], g[1])}"
                    for v, g in zip(values, gains.values(), strict=True))  # fmt: skip
    intro = spec["intro"].format(pooled=pm_text(pm, ph), n=n, per=per)
    lines = ["", f"## {spec['title']}", "", *wrap_text(intro, ""), ""]
    findings: dict[str, Any] = {"headroom": (pm, ph, n, per)}
    lines += _task_oracle(docs / spec["oracle_csv"], rows, task, findings)
    lines += _task_bars(rows, task)
    lines += _task_feedback(docs, task, findings)
    return lines


def _task_oracle(path: Path, headroom_rows: Sequence[Mapping[str, str]], task: str,
                 findings: dict[str, Any] | None = None) -> list[str]:  # fmt: skip
    """The oracle on ``task`` against its bar, the robust open loop (``tuned_best`` in the
    oracle's CSV, checked against the headroom study's episodes of the same medium); its gains
    go to ``findings`` (``oracle``: name, gain, net of its null)."""
    from .medium_bars import TASKS

    spec, key, robust = TASK_SECTIONS[task], TASKS[task].key, TASKS[task].robust
    missing = [*wrap_text(spec["missing"]["oracle"], ""), ""] if spec["missing"] else []
    if not path.exists():
        return missing
    rows = read_csv(path)
    oracles = [p for p in dict.fromkeys(r["policy"] for r in rows) if p.startswith("oracle_r")]
    main = [p for p in oracles if not p.startswith("oracle_null")]
    if not main:
        return missing
    p = main[0]
    null = null_of(p)
    g = paired_gains(rows, p)
    gn = paired_gains(rows, null) if null != p else {}
    net = paired_gains(rows, p, null) if gn else {}
    gm, gh, n = mean_ci(list(g.values()))
    # the medium each packing's episode drew (rows collected before F0 was a column: none)
    medium = {int(r["packing"]): float(r[key]) for r in rows
              if r["policy"] == BAR and r.get(key, "") != ""}  # fmt: skip
    counts = ", ".join(f"{sum(1 for k in g if medium.get(k) == v)} at {v:g}{spec['suffix']}"
                       for v in sorted(set(medium.values())))  # fmt: skip
    text = (f"**The oracle on this task.** `{p}` (the rule of the oracle above), with "
            f"{spec['bar']} as the bar (`tuned_best` in `docs/{path.name}`), on "
            f"{n} validation packings, each {spec['in']} that `reset(seed=k)` draws "
            f"({counts or 'not a column of this CSV: run collect again'}): gain over the bar "
            f"{fmt_ci(gm, gh)}")  # fmt: skip
    if gn:
        nm, nh, _ = mean_ci(list(gn.values()))
        em, eh, en = mean_ci(list(net.values()))
        if findings is not None:
            findings["oracle"] = {"name": p, "null": null, "gain": (gm, gh, n),
                                  "net": (em, eh, en)}  # fmt: skip
        text += (f"; its null control `{null}` (the same rollouts among physically identical "
                 f"candidates) {fmt_ci(nm, nh)}; the oracle net of its null "
                 f"{fmt_ci(em, eh)} ({en} pairs)")  # fmt: skip
        if math.isfinite(eh) and em - eh <= 0.0 <= em + eh:
            text += (". The oracle's gain is then what picking the luckiest of its "
                     "futures gives: its real corrections add nothing measurable to that")
    text += "."
    ref = {(float(r[key]), int(r["packing"])): float(r["return"])
           for r in headroom_rows if r["policy"] == robust}  # fmt: skip
    bar = {(medium[int(r["packing"])], int(r["packing"])): float(r["return"])
           for r in rows if r["policy"] == BAR and int(r["packing"]) in medium}  # fmt: skip
    common = [k for k in bar if k in ref]
    if common:
        dev = max(abs(bar[k] - ref[k]) for k in common)
        text += (f" The bar's episodes equal the headroom study's `{robust}` episodes "
                 f"{spec['same']} to {dev:.1e} in return "
                 f"({len(common)} shared).")  # fmt: skip
    return [*wrap_text(text, ""), ""]


def _task_bars(rows: Sequence[Mapping[str, str]], task: str) -> list[str]:
    """The wider open loop and the closed-loop rules on ``task`` against its robust open loop
    (the bars with rows in the headroom study's CSV)."""
    from .medium_bars import ROOT, TASKS, task_values
    from .medium_headroom import gain_over_robust

    spec, t = TASK_SECTIONS[task], TASKS[task]
    wave = next((r.get("waveform") for r in rows if r["policy"] == t.robust), "") or "triangle"
    texts = {
        "harmonics": "**A wider open loop** (`harmonics` in `agents.rl.medium_bars`: a bias "
                     "and three harmonics of one frequency, seven parameters)",
        "feedback_rule": "**A closed-loop rule with six gains** (`feedback_rule` in "
                         f"`agents.rl.medium_bars`: the {wave} wave plus a swing boost when "
                         "the intruder slows and a steer by the load imbalance of its two "
                         "flanks; its zero gains are the open loop)",
        "feedback_gains": "**The rule's three feedback gains alone** (`feedback_gains`: the "
                          "swing boost and the flank steer on the robust schedule itself, "
                          "which is the search's first trial)",
    }
    lines: list[str] = []
    for bar, head in texts.items():
        if not any(r["policy"] == bar for r in rows):
            continue
        g = gain_over_robust(rows, bar, task_values(task), key=t.key, robust=t.robust)
        m, h, n = g.pop("pooled")
        per = "; ".join(f"{v}{spec['suffix']} {fmt_ci(*x[:2])}" for v, x in g.items())
        text = (f"{head}, tuned by the same CMA-ES search on the mixture, started from the "
                f"robust schedule: its paired gain over the robust schedule is {fmt_ci(m, h)} "
                f"({n} validation episodes; per {spec['unit']}: {per}); its parameters: "
                f"`{(t.search_root / bar).relative_to(ROOT).as_posix()}/best.json`.")  # fmt: skip
        lines += [*wrap_text(text, ""), ""]
    if not lines and spec["missing"]:
        lines = [*wrap_text(spec["missing"]["bars"], ""), ""]
    return lines


# ------------------------------------------------------------------------------ v1's analyses
def _task_feedback(docs: Path, task: str, findings: dict[str, Any]) -> list[str]:
    """On a task with a dither probe's and an oracle's decisions CSVs (``probes_csv``,
    ``decisions_csv`` of :data:`TASK_SECTIONS`): the analyses of v1 on them, the force test and
    what they mean (nothing for a task without them)."""
    spec = TASK_SECTIONS[task]
    if "probes_csv" not in spec or "decisions_csv" not in spec:
        return []
    ep_path, pr_path, de_path = (docs / spec[k] for k in ("oracle_csv", "probes_csv",
                                                          "decisions_csv"))  # fmt: skip
    episodes = read_csv(ep_path) if ep_path.exists() else []
    probes = read_csv(pr_path) if pr_path.exists() else []
    decisions = read_csv(de_path) if de_path.exists() else []
    if not (probes or decisions):
        return []
    oracles = [p for p in dict.fromkeys(r["policy"] for r in decisions) if p.startswith("oracle")]
    lines = ["### Could a policy have made the oracle's choices?", ""]
    intro = (f"The test of the section of that name above, on this task's decisions "
             f"(`docs/{de_path.name}`; the gains y = (R_j - R_bar) E / (F0 d_int) with the "
             "episode's drawn F0): the mean realised gain per decision of the clairvoyant pick, "
             "the best fixed candidate (chosen on the other packings) and the picks by ridge "
             "regressions of each candidate's gain on the open-loop features or on these plus "
             "the env's 15 observations, fitted leaving the packing out. 95% percentile "
             "bootstrap over packings.")  # fmt: skip
    lines += decision_section(decisions, oracles, findings, intro=wrap_text(intro, ""))
    n_pack = len({r["packing"] for r in probes})
    intro = (f"The probe of the section of that name above (every 10 intervals, bias ± 5° and "
             f"swing x (1 ± 0.15) held for 10 intervals, the outcome y = (R+ - R-) E / (F0 "
             f"d_int) read after 5 and after 10, with the episode's drawn F0) on this task's "
             f"bar, in the force each packing's episode draws (`docs/{pr_path.name}`), "
             "with the same ridge regressions "
             f"(standardised features, α = {RIDGE_ALPHA:g}) fitted on {n_pack - 1} packings "
             "and scored on the one left out, in turn, and the open-loop features as the "
             "control. Intervals: 95% percentile bootstrap over packings.")  # fmt: skip
    lines += ["", "### The information test: small dithers", ""]
    lines += information_section(probes, findings, intro=wrap_text(intro, ""))
    lines += _force_in_dithers(findings)
    lines += probe_check(episodes)
    lines += ["", "### Does the observation carry the force?", ""]
    lines += _force_section(probes, findings)
    lines += ["", "### What it means", ""]
    lines += _task_meaning(findings)
    return [*lines, ""]


def _force_in_dithers(findings: dict[str, Any]) -> list[str]:
    """Per dither and horizon of the information test: the out-of-sample R² of its outcome on
    the drawn F0 (hidden from the policy; one indicator per force) with the open-loop features,
    against the observation's, and what the observation adds to the choice of direction (in
    ``findings["force_r2"]``)."""
    out = []
    for dither, h, res, a in findings.get("dither", []):
        if "gain_added" not in res or len(np.unique(a["F0"])) < 2:
            continue
        ind = np.column_stack([a["F0"] == v for v in np.unique(a["F0"])[1:]]).astype(float)
        m, (lo, hi) = cv_r2(np.column_stack([ind, a["open_loop"]]), a["y"], a["groups"])
        findings.setdefault("force_r2", {})[(dither, h)] = (m, lo, hi)
        glo, ghi = res["gain_added_ci"]
        out.append(f"* {dither}, horizon {h}: on the drawn F0 and the open-loop features R² "
                   f"{m:+.3f} [{lo:+.3f}, {hi:+.3f}] (on the observation and the open-loop "
                   f"features {res['models']['observation + open loop']['r2']:+.3f}); taking "
                   f"the sign predicted with the observation gains {res['gain_added']:+.4f} "
                   f"[{glo:+.4f}, {ghi:+.4f}] per probe over the sign predicted from the "
                   "open-loop features alone.")  # fmt: skip
    if not out:
        return []
    return ["", *wrap_text("What the hidden force itself explains of the outcome (the drawn F0, "
                       "which no policy sees, as one indicator per force, in the same "
                       "regressions), and what the observation adds to the choice of "
                       "direction:", ""), "", *out]


def _force_section(probes: Sequence[Mapping[str, str]], findings: dict[str, Any]) -> list[str]:
    """The force test at the branch points :data:`FORCE_STEPS`: accuracy per group of the
    observation's columns against the majority rate; the results go to ``findings``."""
    if not probes:
        return ["(no probe rows yet)"]
    need = ("F0", "step", *(f"obs_{i}" for i in range(15)))
    lacks = [k for k in need if not probes or any(str(r.get(k, "")) == "" for r in probes)]
    forces = sorted({float(r["F0"]) for r in probes} if "F0" not in lacks else set())
    if lacks or len(forces) < 2:
        why = (f"lacks the column(s) {', '.join(f'`{k}`' for k in lacks)}" if lacks else
               f"holds one force only ({', '.join(f'{v:g}' for v in forces)})")  # fmt: skip
        return wrap_text(f"Not measured: the probe CSV {why}, so the drawn force cannot be set "
                     "against the observation (run the dither probe and `collect` again).", "")
    results = {}
    for s in FORCE_STEPS:
        a = force_arrays(probes, s)
        if len(np.unique(a["groups"])) >= 3 and len(np.unique(a["F0"])) >= 2:
            results[s] = force_test(a["obs"], a["F0"], a["groups"])
    if not results:
        return ["(no branch point with three packings and two forces yet)"]
    findings["force"] = results
    s0, first = next(iter(results.items()))
    (fmaj, rate), n = first["majority"], first["n_groups"]
    drawn = force_arrays(probes, s0)["F0"]
    counts = ", ".join(f"{int(np.sum(drawn == v))} at {v:g} N" for v in np.unique(drawn))
    text = ("Because F0 is hidden, the first thing feedback can use is to infer it. At a branch "
            "point s intervals into the episode (the probe's rows: the observation there and "
            f"the F0 the episode drew; {n} packings, {counts}), a nearest-centroid "
            "classifier (the features standardised on the training packings, one centroid per "
            f"force) names the drawn F0, fitted on {n - 1} packings and scored on the one left "
            "out, in turn, from each group of the observation's columns. The table gives the "
            "share of packings named right (95% percentile bootstrap over packings) against "
            f"the rate of always naming the commonest force ({fmaj:g} N: {100 * rate:.0f}%). "
            "s = 0 is the first observation, after the 0.2 s warm-up under the drawn force.")
    names = list(FORCE_FEATURES)
    out = [*wrap_text(text, ""), "",
           "| s (intervals) | " + " | ".join(names) + f" | always {fmaj:g} N |",
           "|---" * (len(names) + 2) + "|"]  # fmt: skip
    for s, res in results.items():
        cells = [f"{100 * m['acc']:.0f}% [{100 * m['acc_ci'][0]:.0f}, "
                 f"{100 * m['acc_ci'][1]:.0f}]" for m in res["sets"].values()]
        out.append(f"| {s} | " + " | ".join(cells) + f" | {100 * res['majority'][1]:.0f}% |")
    above = [k for k in names if all(r["sets"][k]["acc_ci"][0] > r["majority"][1]
                                     for r in results.values())]  # fmt: skip
    lo = {k: min(r["sets"][k]["acc"] for r in results.values()) for k in names}
    hi = {k: max(r["sets"][k]["acc"] for r in results.values()) for k in names}
    span = lambda k: f"{100 * lo[k]:.0f}-{100 * hi[k]:.0f}%"  # noqa: E731
    steps = ", ".join(str(s) for s in results)
    listed = lambda ks: "; ".join(f"{k} ({span(k)})" for k in ks)  # noqa: E731
    below = [k for k in names if k not in above]
    if above:
        text = (f"Above the majority rate at every branch point (s = {steps}; the lower end of "
                f"the interval above it): {listed(above)}." + (f" Not so: {listed(below)}."
                                                                if below else ""))  # fmt: skip
        if "the 8 force sectors" in above:
            text += (" The contact forces on the intruder, which resist the drive, grow with "
                     "F0 and are observed in the fixed unit of 0.8 N, so they give the force "
                     "away from the first observation")
            text += ("; the velocity tells it less reliably (at a given branch point it "
                     "spreads widely from packing to packing under the same force)."
                     if "v_x, v_y" in below else ".")  # fmt: skip
    else:
        text = (f"No group of columns names the force above the majority rate at every branch "
                f"point (s = {steps}): {listed(names)}.")
    return [*out, "", *wrap_text(text, "")]


def _task_meaning(findings: Mapping[str, Any]) -> list[str]:
    """The force task's findings in two bullets: the oracle net of chaos and what the
    observation predicts of the corrections; whether it carries the force."""
    out: list[str] = []
    o = findings.get("oracle")
    parts = []
    if o and o["net"][2] >= 2:
        em, eh, en = o["net"]
        parts.append(f"`{o['name']}` net of its null control `{o['null']}` gains "
                     f"{fmt_ci(em, eh)} ({en} packings): {_vs(em, eh)}")
    for p, res in findings.get("pick", {}).items():
        am, (alo, ahi) = res["added"]
        where = ("above zero" if alo > 0 else
                 "below zero: out of sample, what the regressions find in the observation "
                 "only adds noise to the picks" if ahi < 0 else "contains zero")  # fmt: skip
        parts.append(f"picking among `{p}`'s candidates with the observation gains {am:+.4f} "
                     f"[{alo:+.4f}, {ahi:+.4f}] per decision over picks from the open-loop "
                     f"features alone, of the clairvoyant pick's "
                     f"{res['picks']['clairvoyant'][0]:+.4f} (its interval lies {where})")
        if where == "contains zero":
            parts[-1] = parts[-1].replace("(its interval lies contains zero)",
                                          "(its interval contains zero)")
    dith = findings.get("dither", [])
    if dith:
        dither, h, res, _ = max(dith, key=lambda d: d[2]["r2_added"])
        lo, hi = res["r2_added_ci"]
        text = (f"the most the observation adds to the open-loop features' out-of-sample R² of "
                f"a dither's outcome is {res['r2_added']:+.3f} [{lo:+.3f}, {hi:+.3f}] "
                f"({dither}, horizon {h})")  # fmt: skip
        f_r2 = findings.get("force_r2", {}).get((dither, h))
        if lo > 0 and f_r2:
            obs_r2 = res["models"]["observation + open loop"]["r2"]
            text += (f", {'about what' if f_r2[0] >= 0.8 * obs_r2 else 'against what'} the "
                     f"drawn F0 itself explains (R² {f_r2[0]:+.3f} with the open-loop features "
                     f"against the observation's {obs_r2:+.3f})")
        if lo > 0 and "gain_added" in res:
            glo, ghi = res["gain_added_ci"]
            right = res["models"]["constant"]["sign_right"]
            text += (f"; taking the sign predicted with it gains {res['gain_added']:+.4f} "
                     f"[{glo:+.4f}, {ghi:+.4f}] per probe over the open loop's")
            if glo <= 0:
                text += (f" (one direction is the better at {100 * right:.0f}% of the probes, "
                         "whatever the observation): it predicts how large the dither's effect "
                         "is, not which way to correct")
        parts.append(text)
    if parts:
        out.append("* **The corrections.** " + "; ".join(parts) + ".")
    force = findings.get("force")
    if force:
        s0, r0 = next(iter(force.items()))

        def acc(k: str) -> str:
            m = r0["sets"][k]
            return f"{100 * m['acc']:.0f}% [{100 * m['acc_ci'][0]:.0f}, {100 * m['acc_ci'][1]:.0f}]"

        whole, sectors = "all 15", "the 8 force sectors"
        text = (f"* **The force.** At s = {s0} intervals the whole observation names the drawn "
                f"F0 for {acc(whole)} of the packings" + (
                    f", its 8 force sectors alone for {acc(sectors)}"
                    if sectors in r0["sets"] else "")
                + f" (always naming the commonest force: {100 * r0['majority'][1]:.0f}%)")
        if r0["sets"][whole]["acc_ci"][0] > r0["majority"][1]:
            text += (": the observation carries the force, and a policy can infer it from its "
                     "first observations")
            head = findings.get("headroom")
            if head:
                text += (f". What knowing it is worth to an open loop is the headroom above: a "
                         f"schedule tuned for the episode's force gains {pm_text(*head[:2])} over "
                         f"the mixture's ({head[3]}), which a policy that reads the force from "
                         "its first observations and then plays that force's schedule could "
                         "approach, less what its misreadings cost; the oracle's corrections, "
                         "net of chaos, are a separate and less certain bound")
        else:
            text += ": no sign that the observation carries the force there"
        out.append(text + ".")
    return out or ["(nothing measured yet)"]


def _vs(m: float, h: float) -> str:
    """Where a gain's interval lies against zero and the gain a learner would have to show."""
    if not math.isfinite(h):
        return "no interval"
    where = lambda x: ("lies above" if m - h > x else "lies below" if m + h < x  # noqa: E731
                       else "contains")  # fmt: skip
    return f"its interval {where(0.0)} zero and {where(DECISION_GAIN)} {DECISION_GAIN}"


# ------------------------------------------------------------------------------ cost
def task_costs(docs: Path, task: str) -> list[str]:
    """The cost of ``task``'s episodes (the sums of their ``sim_steps`` and ``wall_s``) and the
    commands that regenerate its CSVs (nothing for a task without ``runs`` or its CSV)."""
    spec = TASK_SECTIONS[task]
    path = docs / spec["oracle_csv"]
    if "runs" not in spec or not path.exists():
        return []
    rows = read_csv(path)
    steps = sum(float(r["sim_steps"]) for r in rows)
    wall = sum(float(r["wall_s"]) for r in rows)
    per = {p: sum(float(r["wall_s"]) for r in rows if r["policy"] == p) / 3600
           for p in dict.fromkeys(r["policy"] for r in rows)}  # fmt: skip
    csvs = {k: f"docs/{spec[f'{k}_csv']}" for k in ("probes", "decisions")}
    from .feedback_value import TASKS

    text = (f"{spec['title']} (`{TASKS[task][0]}`), the episodes of "
            f"`docs/{path.name}` simulated {int(steps):,} env steps in all, in "
            f"{wall / 3600:.2f} core-hours (the sum of their `wall_s`; "
            + ", ".join(f"`{p}` {h:.2f}" for p, h in per.items())
            + f"). Their episode files are kept in `{spec['runs']}`, so that the run resumes "
            "from them:")  # fmt: skip
    out = spec["runs"]
    return ["", text, "",
            f"    NUMBA_NUM_THREADS=1 python -m agents.rl.feedback_value run --task {task} \\",
            f"        --out {out} \\", f"        --policies {spec['policies']}",
            f"    python -m agents.rl.feedback_value collect --out {out} \\",
            f"        --episodes-csv docs/{path.name} \\",
            f"        --probes-csv {csvs['probes']} \\",
            f"        --decisions-csv {csvs['decisions']}",
            "    python -m agents.rl.feedback_value report"]  # fmt: skip


__all__ = ["FORCE_STEPS", "TASK_SECTIONS", "task_costs", "task_section"]
