"""The outputs of :mod:`agents.rl.hp_search`: ``trials.csv`` and ``best.json`` rewritten from the
study (atomically), and ``report``'s Markdown summary of a search."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any

from dem_core.support.files import write_text_atomic

from ..common.outputs import read_rows
from ..common.stats import mean_ci
from .force_entries import FORCES
from .hp_search import (
    BEST_JSON,
    EPISODES_FILE,
    N_STARTUP,
    REFERENCE_DIR,
    RESULT_FILE,
    STUDY_NAME,
    TRIALS_CSV,
    score,
    space_of,
    storage_url,
)


def finished_results(out: Path) -> list[dict[str, Any]]:
    """The results of the study's finished trials, by trial number."""
    import optuna

    study = optuna.load_study(study_name=STUDY_NAME, storage=storage_url(out))
    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    return [json.loads((out / f"trial_{t.number:03d}" / RESULT_FILE).read_text())
            for t in sorted(done, key=lambda t: t.number)]  # fmt: skip


def write_outputs(out: str | os.PathLike[str]) -> dict[str, Any]:
    """Rewrite ``trials.csv`` and ``best.json`` (atomically) from the study; best.json's
    content."""
    import optuna

    out = Path(out)
    study = optuna.load_study(study_name=STUDY_NAME, storage=storage_url(out))
    settings = study.user_attrs["settings"]
    base = json.loads(settings["config"])
    space = space_of(base)
    results = finished_results(out)
    ref_rows = read_rows(out / REFERENCE_DIR / EPISODES_FILE)
    ref = score(ref_rows, settings["packings"])
    fields = ["number", *[p.name for p in space], "score", "ci95", "minus_zero_action",
              *[f"F0_{f:g}" for f in FORCES], "env_steps", "eval_env_steps", "train_wall_s",
              "eval_wall_s", "wall_s"]  # fmt: skip
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in results:
        w.writerow({**r, **r["params"], "ci95": "" if r["ci95"] is None else r["ci95"],
                    "minus_zero_action": r["score"] - ref["score"],
                    **{f"F0_{k}": v for k, v in r["per_force"].items()}})  # fmt: skip
    write_text_atomic(out / TRIALS_CSV, buf.getvalue())
    best = max(results, key=lambda r: (r["score"], -r["number"])) if results else None
    paired = None
    if best is not None:
        diff = [best["per_packing"][p] - ref["per_packing"][p] for p in best["per_packing"]]
        m, h, n = mean_ci(diff)
        paired = {"mean": m, "ci95": None if not math.isfinite(h) else h, "packings": n}
    info = {
        "env_id": base.get("env_id"), "algorithm": str(base.get("algorithm") or "ppo"),
        "config": {**base, "n_timesteps": settings["steps"], "seed": settings["seed"]},
        "packings": settings["packings"], "forces": list(FORCES),
        "seed": settings["seed"],
        "sampler": f"optuna TPESampler(seed={settings['seed']}, n_startup_trials={N_STARTUP}); "
                   "trial 0 the recipe's own values",
        "space": {p.name: p.describe() for p in space},
        "score": "the mean over the training packings of each packing's mean return over the "
                 "three forces (deterministic final model; the return is the progress per "
                 "energy)",
        "best": None if best is None else {
            "number": best["number"], "params": best["params"], "score": best["score"],
            "ci95": best["ci95"], "per_force": best["per_force"],
            "config_entries": {p.path: p.to_config(best["params"][p.name]) for p in space},
            "minus_zero_action": paired},
        "zero_action": {k: ref[k] for k in ("score", "ci95", "per_force", "per_packing")},
        "budget": {
            "trials": len(results), "steps_per_trial": settings["steps"],
            "train_env_steps": sum(r["env_steps"] for r in results),
            "eval_env_steps": sum(r["eval_env_steps"] for r in results) + ref["eval_env_steps"],
            "wall_time_s": sum(r["wall_s"] for r in results) + ref["eval_wall_s"],
            "train_wall_time_s": sum(r["train_wall_s"] for r in results)},
        "sampler_resumes": study.user_attrs.get("sampler_resumes", []),
    }  # fmt: skip
    from .force_leaderboard import json_safe

    info = json_safe(info)
    write_text_atomic(out / BEST_JSON, json.dumps(info, indent=2) + "\n")
    return info


def report(out: str | os.PathLike[str]) -> str:
    """A Markdown summary of a search (its budget, the reference, the trials by score)."""
    out = Path(out)
    path = out / BEST_JSON
    if not path.is_file():
        raise FileNotFoundError(2, "no such file (run `python -m agents.rl.hp_search run` first)",
                                str(path))  # fmt: skip
    b = json.loads(path.read_text())
    rows = read_rows(out / TRIALS_CSV)
    names = list(b["space"])
    bud, ref = b["budget"], b["zero_action"]

    def pm(v: Any) -> str:
        return "" if v in (None, "") else f" ± {float(v):.4f}"

    lines = [f"Hyperparameter search of `{b['algorithm']}` on {b['env_id']}: {bud['trials']} "
             f"trials x {bud['steps_per_trial']} env steps ({bud['train_env_steps']} training "
             f"env steps, {bud['eval_env_steps']} played, {bud['wall_time_s'] / 3600:.2f} h), "
             f"{b['sampler']}; scored on training packings {b['packings']} x F0 {b['forces']}.",
             "", f"Zero-action start: {ref['score']:.4f}{pm(ref['ci95'])}."]  # fmt: skip
    if b["best"] is not None:
        best, d = b["best"], b["best"]["minus_zero_action"]
        lines.append(f"Best: trial {best['number']}, {best['score']:.4f}{pm(best['ci95'])} "
                     f"({d['mean']:+.4f}{pm(d['ci95'])} over the start, paired over packings): "
                     f"{json.dumps(best['config_entries'])}.")  # fmt: skip
    head = ["trial", *names, "score", "minus zero action", "steps", "wall s"]
    lines += ["", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for r in sorted(rows, key=lambda r: -float(r["score"])):
        lines.append(f"| {r['number']} | " + " | ".join(_short(r[n]) for n in names)
                     + f" | {float(r['score']):.4f} | {float(r['minus_zero_action']):+.4f} | "
                     f"{r['env_steps']} | {float(r['wall_s']):.0f} |")
    if b["sampler_resumes"]:
        lines += ["", "Sampler notes: " + "; ".join(b["sampler_resumes"])]
    return "\n".join(lines) + "\n"


def _short(v: str) -> str:
    try:
        return f"{float(v):.4g}"
    except ValueError:
        return v


__all__ = ["finished_results", "report", "write_outputs"]
