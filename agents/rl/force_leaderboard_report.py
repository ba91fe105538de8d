"""The report of the GranularIntruderUnknownForce-v0 board (``python -m
agents.rl.force_leaderboard report``): the tables, the primary endpoint and its verdict, the
secondary comparisons, the controls and the learning curves of the evaluation plan
(docs/leaderboard.md).

The unit of every comparison is the packing. An entry's value on a packing is its mean return
over the three forces (the task's expected return under its uniform draw); a learned entry's is
the mean of that over its training seeds (its seed mean), on the packings every seed played.
Means over packings have 95% Student t intervals; the primary endpoint, the paired difference
learned - bar over the test packings, has a 95% BCa bootstrap interval too
(:func:`agents.common.stats.bca_interval`, 10,000 resamples of the packings), and the learned
entry *beats the bar* only if both intervals lie above zero. Rows of another env, and an
(entry, seed, packing) without all three forces, are refused.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.support.files import write_text_atomic

from ..common.outputs import read_rows
from ..common.stats import bca_interval, mean_ci
from .force_entries import ENV_ID, FORCES

SPLITS = {"validation": "validation packings 8-23", "test": "test packings 100-163",
          "other": "other packings"}  # fmt: skip
BARS = ("open_loop", "closed_loop_rule")


@dataclass
class Entry:
    """One entry's returns: ``returns[seed][split][packing][F0]``."""

    name: str
    family: str
    kind: str
    returns: dict[str, dict[str, dict[int, dict[str, float]]]] = field(default_factory=dict)
    texts: dict[tuple[str, int, str], str] = field(default_factory=dict)  # the CSV's returns
    identities: set[str] = field(default_factory=set)

    @property
    def seeds(self) -> list[str]:
        return sorted(self.returns, key=lambda s: (len(s), s))

    def splits(self) -> set[str]:
        return {sp for by in self.returns.values() for sp in by}


def load_board(csv: str | Path) -> dict[str, Entry]:
    """The entries of the CSV; a ValueError for rows of another env or missing forces."""
    rows = read_rows(csv)
    if not rows:
        raise ValueError(f"{csv}: no rows; run `python -m agents.rl.force_leaderboard evaluate`")
    other = sorted({r.get("env_id", "") for r in rows} - {ENV_ID})
    if other:
        n = sum(r.get("env_id", "") != ENV_ID for r in rows)
        raise ValueError(f"{csv}: {n} rows of env {other}; this board is {ENV_ID} only (its "
                         "rows are played by `python -m agents.rl.force_leaderboard evaluate`)")
    out: dict[str, Entry] = {}
    for r in rows:
        e = out.setdefault(r["policy"], Entry(r["policy"], r["family"], r.get("kind", "")))
        p, f = int(r["packing"]), f"{float(r['F0']):g}"
        if f not in {f"{x:g}" for x in FORCES}:
            raise ValueError(f"{csv}: entry {e.name!r} packing {p} has F0 = {f} N; the task's "
                             f"forces are {', '.join(f'{x:g}' for x in FORCES)} N")  # fmt: skip
        split = r.get("split") or ("test" if 100 <= p <= 163 else
                                   "validation" if 8 <= p <= 23 else "other")  # fmt: skip
        seed = str(r.get("train_seed", ""))
        e.returns.setdefault(seed, {}).setdefault(split, {}).setdefault(p, {})[f] = float(
            r["return"])
        e.texts[(seed, p, f)] = r["return"]
        e.identities.add(r.get("identity", ""))
    for e in out.values():
        for seed, by in e.returns.items():
            for per in by.values():
                for p, got in per.items():
                    missing = [f"{x:g}" for x in FORCES if f"{x:g}" not in got]
                    if missing:
                        who = f" (train_seed {seed})" if seed else ""
                        raise ValueError(
                            f"{csv}: entry {e.name!r}{who} packing {p} lacks F0 = "
                            f"{', '.join(missing)} N; every packing is played under the three "
                            "forces (`evaluate` resumes the missing episodes)")
    return out


def values(e: Entry, split: str, force: float | None = None,
           seed: str | None = None) -> dict[int, float]:  # fmt: skip
    """Per packing of ``split``: the mean over the forces (or the return at ``force``), averaged
    over the entry's seeds (or of ``seed`` alone), on the packings every seed played."""
    seeds = [seed] if seed is not None else e.seeds
    per = [e.returns.get(s, {}).get(split, {}) for s in seeds]
    common = set.intersection(*(set(p) for p in per)) if per else set()

    def one(got: Mapping[str, float]) -> float:
        return got[f"{force:g}"] if force is not None else float(np.mean(list(got.values())))

    return {p: float(np.mean([one(by[p]) for by in per])) for p in sorted(common)}


def paired(a: Mapping[int, float], b: Mapping[int, float]) -> np.ndarray:
    """a - b on the packings both have, in packing order."""
    return np.array([a[p] - b[p] for p in sorted(set(a) & set(b))], dtype=float)


def endpoint(diffs: np.ndarray, n_boot: int = 10_000, seed: int = 0) -> dict[str, float]:
    """Mean, 95% t interval and 95% BCa interval of paired differences."""
    m, h, n = mean_ci(list(diffs))
    lo, hi = bca_interval(diffs, n_resamples=n_boot, seed=seed) if n >= 2 else (math.nan,) * 2
    return {"mean": m, "t_low": m - h, "t_high": m + h, "bca_low": lo, "bca_high": hi, "n": n}


def verdict(ep: Mapping[str, float], learned: str, bar: str) -> str:
    """The one-line verdict: *beats the bar* only if both intervals lie above zero."""
    if ep["n"] < 2 or not all(math.isfinite(ep[k]) for k in ("t_low", "bca_low")):
        return f"`{learned}` against `{bar}`: too few pairs ({ep['n']}) for a verdict."
    if ep["t_low"] > 0 and ep["bca_low"] > 0:
        return f"**`{learned}` beats the bar** `{bar}`: both 95% intervals lie above zero."
    if ep["t_high"] < 0 and ep["bca_high"] < 0:
        return (f"**`{learned}` does not beat the bar** `{bar}`: both 95% intervals lie below "
                "zero (it is worse).")  # fmt: skip
    return (f"**`{learned}` does not beat the bar** `{bar}`: an interval reaches zero or "
            "below.")  # fmt: skip


def _pm(m: float, h: float, signed: bool = False) -> str:
    if not math.isfinite(m):
        return "-"
    s = f"{m:+.4f}" if signed else f"{m:.4f}"
    return f"{s} ± {h:.4f}" if math.isfinite(h) else s


def _interval(lo: float, hi: float) -> str:
    return f"[{lo:+.4f}, {hi:+.4f}]" if math.isfinite(lo) and math.isfinite(hi) else "-"


def entries_table(board: Mapping[str, Entry], split: str) -> list[str]:
    lines = [f"### {SPLITS[split].capitalize()}", "",
             "| entry | family | seeds | packings | return ± 95% CI | "
             + " | ".join(f"F0 = {f:g} N" for f in FORCES) + " |",
             "|---|---|---|---|---|" + "---|" * len(FORCES)]  # fmt: skip
    ranked = sorted((e for e in board.values() if split in e.splits()),
                    key=lambda e: -_mean(values(e, split)))  # fmt: skip
    for e in ranked:
        v = values(e, split)
        m, h, n = mean_ci(list(v.values()))
        cells = [_pm(*mean_ci(list(values(e, split, f).values()))[:2]) for f in FORCES]
        seeds = ", ".join(e.seeds) if e.seeds != [""] else "-"
        lines.append(f"| `{e.name}` | {e.family} | {seeds} | {n} | {_pm(m, h)} | "
                     + " | ".join(cells) + " |")  # fmt: skip
    return lines


def _mean(v: Mapping[int, float]) -> float:
    return float(np.mean(list(v.values()))) if v else -math.inf


def choose(board: Mapping[str, Entry], families: Sequence[str], given: str | None,
           what: str) -> tuple[str, str]:  # fmt: skip
    """(name, how chosen): ``given``, else the entry of ``families`` of best validation mean."""
    if given is not None:
        if given not in board:
            raise ValueError(f"--{what}: no entry {given!r} in the rows ({sorted(board)})")
        return given, "given with --" + what
    cands = [e for e in board.values() if e.family in families and "validation" in e.splits()]
    if "learned" in families and any(_best_checkpoints(e) for e in cands):
        # the plan's final models (validation_best.json's checkpoints), not @N or @final ones
        cands = [e for e in cands if _best_checkpoints(e)]
    if not cands:
        raise ValueError(f"--{what}: no {'/'.join(families)} entry played on the validation "
                         f"packings to choose from; name one with --{what}")  # fmt: skip
    best = max(cands, key=lambda e: _mean(values(e, "validation")))
    how = f"the {'/'.join(families)} entry of best validation mean"
    if "learned" in families and _best_checkpoints(best):
        how += " among those played at their runs' validation_best checkpoints"
    return best.name, how


def _best_checkpoints(e: Entry) -> bool:
    """Whether every row of ``e`` was played by a run's validation_best.json checkpoint."""
    return all(i.endswith("(validation_best)") for i in e.identities)


def write_report(csv: str | Path, out: str | Path, *, bar: str | None = None,
                 learned: str | None = None, robust: str = "tuned_force_mixture",
                 reference: str = "clairvoyant", runs: Sequence[str | Path] = (),
                 figures: str | Path | None = None, n_boot: int = 10_000,
                 seed: int = 0) -> str:  # fmt: skip
    """Write the report (Markdown, with a learning-curve figure per run) and return it."""
    board = load_board(csv)
    out = Path(out)
    figures = Path(figures) if figures is not None else out.parent / "figures"
    bar, bar_how = choose(board, BARS, bar, "bar")
    learned, learned_how = choose(board, ("learned",), learned, "learned")
    lines = [
        f"# {ENV_ID}: the board", "",
        "The evaluation plan of docs/leaderboard.md (\"GranularIntruderUnknownForce-v0: the "
        "evaluation plan\"), from the rows of `" + Path(csv).name + "` (one per entry, training "
        "seed, packing and drive force; `python -m agents.rl.force_leaderboard evaluate`). An "
        "entry's value on a packing is its mean return (progress per energy) over the three "
        "forces, averaged over its training seeds for a learned entry; intervals are 95% "
        "Student t over packings.", "",
        "## Entries", "",
    ]  # fmt: skip
    splits = [s for s in SPLITS if any(s in e.splits() for e in board.values())]
    for split in splits:
        lines += [*entries_table(board, split), ""]
    lines += ["## The choices", "",
              f"- The bar: `{bar}` ({bar_how}).",
              f"- The learned entry: `{learned}` ({learned_how}; seeds "
              f"{', '.join(board[learned].seeds)}).", ""]  # fmt: skip
    split = "test" if all("test" in board[n].splits() for n in (bar, learned)) else "validation"
    lines += _primary(board, learned, bar, split, n_boot, seed)
    lines += _secondary(board, learned, bar, robust, reference, split, n_boot, seed)
    lines += _controls(board, robust)
    lines += _curves(runs, figures, out.parent)
    text = "\n".join(lines) + "\n"
    write_text_atomic(out, text)
    return text


def _primary(board, learned: str, bar: str, split: str, n_boot: int, seed: int) -> list[str]:
    diffs = paired(values(board[learned], split), values(board[bar], split))
    ep = endpoint(diffs, n_boot, seed)
    head = ["## Primary endpoint", ""]
    if split != "test":
        head += ["Not yet played on the test packings (`evaluate --test`): the same comparison "
                 "on the validation packings, which chose the entries, is shown as a check, "
                 "not as the endpoint.", ""]  # fmt: skip
    return [*head,
            f"The paired difference `{learned}` (seed mean) - `{bar}` over the {SPLITS[split]}:",
            "", "| difference | mean | 95% t interval | 95% BCa interval | pairs |",
            "|---|---|---|---|---|",
            f"| `{learned}` - `{bar}` | {ep['mean']:+.4f} | "
            f"{_interval(ep['t_low'], ep['t_high'])} | "
            f"{_interval(ep['bca_low'], ep['bca_high'])} | {ep['n']} |", "",
            ("" if split == "test" else "(validation) ") + verdict(ep, learned, bar),
            "", f"BCa: {n_boot} resamples of the packings, seed {seed}.", ""]  # fmt: skip


def _row(label: str, ep: Mapping[str, float]) -> str:
    return (f"| {label} | {ep['mean']:+.4f} | {_interval(ep['t_low'], ep['t_high'])} | "
            f"{_interval(ep['bca_low'], ep['bca_high'])} | {ep['n']} |")  # fmt: skip


def _secondary(board, learned: str, bar: str, robust: str, reference: str, split: str,
               n_boot: int, seed: int) -> list[str]:  # fmt: skip
    L, B = board[learned], board[bar]
    lines = [f"## Secondary comparisons ({SPLITS[split]})", "",
             "| comparison | mean | 95% t interval | 95% BCa interval | pairs |",
             "|---|---|---|---|---|"]  # fmt: skip
    for f in FORCES:
        ep = endpoint(paired(values(L, split, f), values(B, split, f)), n_boot, seed)
        lines.append(_row(f"`{learned}` - `{bar}` at F0 = {f:g} N", ep))
    for s in L.seeds:
        ep = endpoint(paired(values(L, split, seed=s), values(B, split)), n_boot, seed)
        lines.append(_row(f"`{learned}` seed {s} - `{bar}`", ep))
    for other in (f"{learned}_distilled", f"{learned}_stochastic"):
        if other in board and split in board[other].splits():
            ep = endpoint(paired(values(L, split), values(board[other], split)), n_boot, seed)
            lines.append(_row(f"`{learned}` - `{other}`", ep))
    lines.append("")
    if robust in board and reference in board:
        R, C = values(board[robust], split), values(board[reference], split)
        common = sorted(set(R) & set(C) & set(values(L, split)))
        gain_l = paired({p: values(L, split)[p] for p in common}, R)
        gain_c = paired({p: C[p] for p in common}, R)
        if len(common) >= 2 and abs(float(np.mean(gain_c))) > 0:
            frac = float(np.mean(gain_l) / np.mean(gain_c))
            lo, hi = bca_interval(np.column_stack([gain_l, gain_c]),
                                  lambda x: float(np.mean(x[:, 0]) / np.mean(x[:, 1])),
                                  n_resamples=n_boot, seed=seed)  # fmt: skip
            lines += [f"The clairvoyant reference `{reference}` gains "
                      f"{_pm(*mean_ci(list(gain_c))[:2], signed=True)} over `{robust}`, "
                      f"`{learned}` {_pm(*mean_ci(list(gain_l))[:2], signed=True)}: it takes "
                      f"{frac:.2f} of the clairvoyant gain (95% BCa {_interval(lo, hi)}, the "
                      f"ratio of the mean gains; {len(common)} packings).", ""]  # fmt: skip
    return lines


def _controls(board: Mapping[str, Entry], robust: str) -> list[str]:
    zeros = [e for e in board.values() if e.kind == "zero_action"]
    if not zeros or robust not in board:
        return []
    lines = ["## Controls", ""]
    ref = board[robust].texts
    for e in zeros:
        pairs = [(k, v) for k, v in e.texts.items() if ("", k[1], k[2]) in ref]
        same = sum(float(v) == float(ref[("", k[1], k[2])]) for k, v in pairs)
        ok = "**equal to the bit**" if pairs and same == len(pairs) else "**not equal**"
        lines.append(f"- `{e.name}` (action 0 in the residual mode) against `{robust}`: {ok} "
                     f"on {same} of {len(pairs)} common episodes.")  # fmt: skip
    return [*lines, ""]


def _curves(runs: Sequence[str | Path], figures: Path, md_dir: Path) -> list[str]:
    if not runs:
        return []
    lines = ["## Learning curves", "",
             "Validation mean ± 95% t CI (each packing's mean over the three forces, "
             "deterministic policy) of each run's checkpoints (`python -m "
             "agents.rl.force_leaderboard curve`); the wall time is the training's (its source "
             "in the last column: `progress.csv`, SB3's logged learning time, or `mtime`, the "
             "checkpoint files').", "",
             "| run | packings | best checkpoint | its validation mean | final checkpoint | its "
             "mean | wall time of the best (s) | source |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    figs = []
    for run in map(Path, runs):
        best_file = run / "validation_best.json"
        if not best_file.is_file():
            raise FileNotFoundError(f"{best_file}: no such file (run `curve --run {run}`)")
        best = json.loads(best_file.read_text())
        vals = [math.nan if best.get(k) is None else float(best[k])
                for k in ("validation_mean", "validation_ci95", "final_validation_mean",
                          "final_validation_ci95")]  # fmt: skip
        wall = "-" if best.get("wall_time_s") is None else f"{best['wall_time_s']:.0f}"
        lines.append(f"| `{run.name}` | {len(best['packings'])} | {best['steps']} | "
                     f"{_pm(*vals[:2])} | {best['final_steps']} | {_pm(*vals[2:])} | {wall} | "
                     f"{best.get('wall_time_source') or '-'} |")  # fmt: skip
        path = curve_figure(run, best, figures / f"unknown_force_curve_{run.name}.png")
        rel = path.relative_to(md_dir) if path.is_relative_to(md_dir) else path
        figs.append(f"![validation curve of {run.name}]({rel.as_posix()})")
    return [*lines, "", *figs, ""]


def curve_figure(run: Path, best: Mapping[str, Any], path: Path) -> Path:
    """The validation mean ± 95% CI against env steps and against wall time (s)."""
    from ..common.figures import subplots

    pts = best["curve"]
    steps = np.array([p["steps"] for p in pts], dtype=float)
    mean = np.array([p["mean"] for p in pts])
    half = np.array([p["ci95"] if p["ci95"] is not None and math.isfinite(p["ci95"]) else 0.0
                     for p in pts])  # fmt: skip
    wall = np.array([np.nan if p["wall_time_s"] is None else p["wall_time_s"] for p in pts])
    fig, axes = subplots(1, 2, figsize=(9, 3.4), sharey=True)
    source = best.get("wall_time_source") or "not recorded"
    for ax, x, label in ((axes[0], steps, "env steps"),
                         (axes[1], wall / 3600.0, f"training wall time (h, {source})")):
        ok = np.isfinite(x)
        ax.errorbar(x[ok], mean[ok], yerr=half[ok], marker="o", ms=3, capsize=2)
        at = x[list(steps).index(best["steps"])]
        if math.isfinite(at):
            ax.axvline(at, ls=":", color="C1", label="best checkpoint")
        ax.set_xlabel(label)
    axes[0].set_ylabel("validation return")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{run.name}: validation mean, {len(best['packings'])} packings x "
                 f"{len(best['forces'])} forces")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


__all__ = ["Entry", "curve_figure", "endpoint", "load_board", "paired", "values", "verdict",
           "write_report"]
