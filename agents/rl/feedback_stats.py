"""The statistics of the value-of-feedback report (:mod:`agents.rl.feedback_report`): the
information test of the dither probe and the test of whether a policy could have made the
oracle's choices.


The information test regresses, per probe and dither direction, the antithetic outcome

    y = (R+ - R-) E / (F0 d_int)

(R+- the running ratio ``horizon`` intervals after the branch point with the dither +-d, E the
bar's charged energy then; to first order (dx+ - dx-)/d_int - R (dE+ - dE-)/(F0 d_int), the
Dinkelbach form of the ratio's change, in intruder diameters) on what a policy sees at the
branch point, by ridge regressions on standardised features, cross-validated leaving one
packing out. The open-loop features (the schedule's phase and the time) are a control: what they
predict, an open-loop schedule can use too; feedback is worth what the observation adds to them.
Intervals are percentile bootstraps over packings (the unit of replication) of the
out-of-sample predictions.

On a task whose drive force F0 is drawn per episode and hidden, the force test asks whether the
observation at a branch point carries it: a nearest-centroid classifier of the drawn F0,
cross-validated leaving one packing out, per group of observation columns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

RIDGE_ALPHA = 1.0
N_BOOT = 2000
#: Names of GranularIntruder-v1's angle-mode observation (the env's docstring).
OBS_NAMES = ("y", "v_x", "v_y", "cos_theta", "sin_theta", "phi_loc", "Z",
             *(f"sector_{i}" for i in range(8)))  # fmt: skip
N_OBS = 15


# ------------------------------------------------------------------------------ regression
def ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float = RIDGE_ALPHA):
    """A ridge regression on standardised columns (intercept not penalised): a predictor."""
    mu = x.mean(axis=0)
    sd = x.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    z = (x - mu) / sd
    ym = y.mean()
    n_feat = z.shape[1]
    coef = np.linalg.solve(z.T @ z + alpha * np.eye(n_feat), z.T @ (y - ym)) if n_feat else None

    def predict(xn: np.ndarray) -> np.ndarray:
        if coef is None:
            return np.full(len(xn), ym)
        return ym + ((xn - mu) / sd) @ coef

    return predict


def cv_predictions(x: np.ndarray, y: np.ndarray, groups: np.ndarray,
                   alpha: float = RIDGE_ALPHA) -> np.ndarray:  # fmt: skip
    """Out-of-sample predictions, leaving one group (packing) out at a time."""
    out = np.empty_like(y, dtype=float)
    for g in np.unique(groups):
        test = groups == g
        out[test] = ridge_fit(x[~test], y[~test], alpha)(x[test])
    return out


def r2(y: np.ndarray, pred: np.ndarray) -> float:
    """1 - SSE / SST (SST about y's mean): below 0 when the prediction is worse than a constant."""
    sst = float(((y - y.mean()) ** 2).sum())
    return 1.0 - float(((y - pred) ** 2).sum()) / sst if sst > 0 else float("nan")


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def bootstrap_by_group(groups: np.ndarray, stat, n_boot: int = N_BOOT, seed: int = 0,
                       level: float = 0.95) -> tuple[float, float]:  # fmt: skip
    """Percentile interval of ``stat(index)`` over resamples of whole groups."""
    rng = np.random.default_rng(seed)
    ids = np.unique(groups)
    members = [np.flatnonzero(groups == g) for g in ids]
    vals = []
    for _ in range(n_boot):
        pick = rng.integers(0, len(ids), len(ids))
        v = stat(np.concatenate([members[i] for i in pick]))
        if math.isfinite(v):
            vals.append(v)
    lo, hi = np.quantile(vals, [0.5 - level / 2, 0.5 + level / 2]) if vals else (np.nan,) * 2
    return float(lo), float(hi)


def open_loop_features(phase: np.ndarray, t_frac: np.ndarray) -> np.ndarray:
    """What an open-loop schedule knows: its phase (two harmonics) and the time."""
    return np.column_stack([np.sin(phase), np.cos(phase), np.sin(2 * phase), np.cos(2 * phase),
                            t_frac])  # fmt: skip


def information_test(
    obs: np.ndarray, open_loop: np.ndarray, y: np.ndarray, groups: np.ndarray,
    gain_plus: np.ndarray | None = None, gain_minus: np.ndarray | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Cross-validated fits of ``y`` on nothing, the open-loop features, the observation and
    both; per model the out-of-sample R^2 and correlation with bootstrap intervals, the share of
    signs right, and (given the per-probe gains of the +d and -d branches over the bar) the mean
    gain of taking the predicted direction against a coin flip and against the clairvoyant pick."""
    models = {"constant": np.zeros((len(y), 0)), "open loop": open_loop, "observation": obs,
              "observation + open loop": np.column_stack([obs, open_loop])}  # fmt: skip
    preds = {name: cv_predictions(x, y, groups) for name, x in models.items()}
    out: dict[str, Any] = {"n": int(len(y)), "n_groups": int(len(np.unique(groups))),
                           "models": {}}  # fmt: skip
    for name, pr in preds.items():
        res = {
            "r2": r2(y, pr),
            "r2_ci": bootstrap_by_group(groups, lambda i, pr=pr: r2(y[i], pr[i])),
            "corr": _corr(pr, y),
            "corr_ci": bootstrap_by_group(groups, lambda i, pr=pr: _corr(pr[i], y[i])),
            "sign_right": float(np.mean(np.sign(pr) == np.sign(y))),
        }
        if gain_plus is not None and gain_minus is not None:
            take = np.where(pr > 0, gain_plus, gain_minus)
            coin = 0.5 * (gain_plus + gain_minus)
            res["gain_vs_coin"] = float(np.mean(take - coin))
            res["gain_vs_coin_ci"] = bootstrap_by_group(
                groups, lambda i, t=take, c=coin: float(np.mean(t[i] - c[i])))
        out["models"][name] = res
    a, b = preds["observation + open loop"], preds["open loop"]
    out["r2_added"] = r2(y, a) - r2(y, b)
    out["r2_added_ci"] = bootstrap_by_group(groups, lambda i: r2(y[i], a[i]) - r2(y[i], b[i]))
    if gain_plus is not None and gain_minus is not None:
        best = np.maximum(np.maximum(gain_plus, gain_minus), 0.0)
        out["clairvoyant_vs_coin"] = float(np.mean(best - 0.5 * (gain_plus + gain_minus)))
        # what the observation adds to the choice of direction: the gain of taking the sign
        # predicted with it over the one predicted from the open-loop features alone
        d = np.where(a > 0, gain_plus, gain_minus) - np.where(b > 0, gain_plus, gain_minus)
        out["gain_added"] = float(d.mean())
        out["gain_added_ci"] = bootstrap_by_group(groups, lambda i: float(d[i].mean()))
    return out


def cv_r2(x: np.ndarray, y: np.ndarray, groups: np.ndarray) -> tuple[float, tuple[float, float]]:
    """The out-of-sample R^2 of a ridge regression of ``y`` on ``x`` (leaving one packing out)
    and its bootstrap interval over packings."""
    pr = cv_predictions(x, y, groups)
    return r2(y, pr), bootstrap_by_group(groups, lambda i: r2(y[i], pr[i]))


def probe_arrays(rows: Sequence[Mapping[str, str]], dither: str,
                 horizon: int) -> dict[str, np.ndarray]:  # fmt: skip
    """The regression's arrays from the probe rows, for one dither direction and horizon."""
    keep = [r for r in rows if r.get(f"{dither}_plus_h{horizon}", "") not in ("", None)]
    f = lambda k: np.array([float(r[k]) for r in keep])  # noqa: E731
    scale = f("energy_after") / (f("F0") * f("intruder_diameter"))
    plus, minus, base = f(f"{dither}_plus_h{horizon}"), f(f"{dither}_minus_h{horizon}"), \
        f(f"base_h{horizon}")  # fmt: skip
    steps = f("step")
    return {
        "obs": np.column_stack([f(f"obs_{i}") for i in range(N_OBS)]),
        "open_loop": open_loop_features(f("phase"), steps / max(steps.max(), 1.0)),
        "y": (plus - minus) * scale,
        "gain_plus": (plus - base) * scale,
        "gain_minus": (minus - base) * scale,
        "groups": np.array([int(r["packing"]) for r in keep]),
        "F0": f("F0"),
    }


def decision_arrays(rows: Sequence[Mapping[str, str]], policy: str) -> dict[str, np.ndarray]:
    """From an oracle's decision rows: per decision and candidate j >= 1 its gain over the bar
    (candidate 0) after the horizon, y_j = (R_j - R_0) E / (F0 d_int) with E ~ the episode's
    mean charged power x the time at the horizon's end; the features; the packings."""
    keep = [r for r in rows if r["policy"] == policy]
    if not keep:
        raise ValueError(f"no decisions of {policy!r}")
    k = max(int(c[6:]) for c, v in keep[0].items()
            if c.startswith("ratio_") and c[6:].isdigit() and v != "")  # fmt: skip
    f = lambda key: np.array([float(r[key]) for r in keep])  # noqa: E731
    t_end = (f("step") + f("horizon_steps")) * f("dt")
    scale = f("mean_charged_power") * t_end / (f("F0") * f("intruder_diameter"))
    r0 = f("ratio_0")
    y = np.column_stack([(f(f"ratio_{j}") - r0) * scale for j in range(1, k + 1)])
    steps = f("step")
    return {"y": y, "obs": np.column_stack([f(f"obs_{i}") for i in range(N_OBS)]),
            "open_loop": open_loop_features(f("phase"), steps / max(steps.max(), 1.0)),
            "groups": np.array([int(r["packing"]) for r in keep])}  # fmt: skip


def pick_test(y: np.ndarray, features: Mapping[str, np.ndarray],
              groups: np.ndarray) -> dict[str, Any]:  # fmt: skip
    """Could a policy have made the oracle's choices? Per decision, ``y[:, j]`` is candidate
    j+1's gain over the bar (candidate 0, gain 0). Realised mean gain per decision, with
    packing-bootstrap intervals, of: the clairvoyant pick (the oracle's), the best fixed
    candidate (chosen on the other packings), and picks by the predicted gains of ridge
    regressions on each feature set (out of sample, leaving one packing out)."""
    n, m = y.shape
    full = np.column_stack([np.zeros(n), y])
    picks: dict[str, np.ndarray] = {"clairvoyant": full.max(axis=1)}
    fixed = np.empty(n)
    for g in np.unique(groups):
        test = groups == g
        j = int(np.argmax(np.r_[0.0, y[~test].mean(axis=0)]))
        fixed[test] = full[test, j]
    picks["best fixed candidate"] = fixed
    r2s: dict[str, list[float]] = {}
    for name, x in features.items():
        pred = np.column_stack([np.zeros(n)] + [cv_predictions(x, y[:, j], groups)
                                                for j in range(m)])  # fmt: skip
        picks[f"predicted from {name}"] = full[np.arange(n), np.argmax(pred, axis=1)]
        r2s[name] = [r2(y[:, j], pred[:, j + 1]) for j in range(m)]
    out: dict[str, Any] = {"n": n, "picks": {}, "r2": r2s}
    for name, g in picks.items():
        out["picks"][name] = (float(g.mean()),
                              bootstrap_by_group(groups, lambda i, g=g: float(g[i].mean())))
    names = [f"predicted from {k}" for k in features]
    if len(names) == 2:
        a, b = picks[names[1]], picks[names[0]]
        out["added"] = (float((a - b).mean()),
                        bootstrap_by_group(groups, lambda i: float((a[i] - b[i]).mean())))
    return out


# ------------------------------------------------------------------------------ the hidden force
#: What the force test reads the drawn F0 from: groups of the observation's columns
#: (:data:`OBS_NAMES`).
FORCE_FEATURES = {
    "all 15": tuple(range(N_OBS)),
    "v_x": (1,),
    "v_x, v_y": (1, 2),
    "the 8 force sectors": tuple(range(7, 15)),
    "φ_loc, Z": (5, 6),
}


def nearest_centroid_cv(x: np.ndarray, labels: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Out-of-sample class predictions, leaving one group (packing) out at a time: the nearest
    class centroid (Euclidean) in the features standardised on the training fold (a column
    constant there counts for nothing)."""
    out = np.empty(len(labels), dtype=labels.dtype)
    for g in np.unique(groups):
        test = groups == g
        xt, lt = x[~test], labels[~test]
        mu, sd = xt.mean(axis=0), xt.std(axis=0)
        sd = np.where(sd > 0, sd, np.inf)
        classes = np.unique(lt)
        cent = np.array([((xt[lt == c] - mu) / sd).mean(axis=0) for c in classes])
        d = ((((x[test] - mu) / sd)[:, None, :] - cent[None]) ** 2).sum(axis=-1)
        out[test] = classes[np.argmin(d, axis=1)]
    return out


def force_test(
    obs: np.ndarray, force: np.ndarray, groups: np.ndarray,
    feature_sets: Mapping[str, Sequence[int]] = FORCE_FEATURES,
) -> dict[str, Any]:  # fmt: skip
    """Does the observation carry the hidden force? Per set of observation columns, the share
    of branch points whose drawn ``force`` a nearest-centroid classifier names right out of
    sample (:func:`nearest_centroid_cv`), with a bootstrap interval over packings, against the
    rate of always naming the most common force."""
    values, counts = np.unique(force, return_counts=True)
    out: dict[str, Any] = {"n": int(len(force)), "n_groups": int(len(np.unique(groups))),
                           "majority": (float(values[np.argmax(counts)]),
                                        float(counts.max() / len(force))),
                           "sets": {}}  # fmt: skip
    for name, cols in feature_sets.items():
        right = (nearest_centroid_cv(obs[:, list(cols)], force, groups) == force).astype(float)
        out["sets"][name] = {"acc": float(right.mean()),
                             "acc_ci": bootstrap_by_group(groups,
                                                          lambda i, r=right: float(r[i].mean()))}
    return out


def force_arrays(rows: Sequence[Mapping[str, str]], step: int) -> dict[str, np.ndarray]:
    """The force test's arrays from the probe rows at one branch point (``step`` intervals into
    the episode): the observation, the episode's drawn F0, the packings."""
    keep = [r for r in rows if int(r["step"]) == int(step)]
    f = lambda k: np.array([float(r[k]) for r in keep])  # noqa: E731
    return {"obs": np.column_stack([f(f"obs_{i}") for i in range(N_OBS)]) if keep else
            np.zeros((0, N_OBS)), "F0": f("F0"),
            "groups": np.array([int(r["packing"]) for r in keep])}  # fmt: skip


__all__ = ["bootstrap_by_group", "cv_predictions", "cv_r2", "decision_arrays", "force_arrays",
           "force_test", "information_test", "nearest_centroid_cv", "open_loop_features",
           "pick_test", "probe_arrays", "r2", "ridge_fit"]  # fmt: skip
