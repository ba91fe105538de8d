"""A closed-loop bar: the tuned open loop plus two sensed corrections, six gains in all.

    python -m agents.rl.feedback_rule search --out docs/unknown_medium_search/feedback_rule
    python -m agents.rl.feedback_rule evaluate --search docs/unknown_medium_search/feedback_rule
    python -m agents.rl.feedback_rule report

A learner on ``GranularIntruderUnknownMedium-v0`` has to beat more than the best open-loop
schedule: a simple structured rule that reads the observation may already capture what
feedback is worth. :class:`FeedbackRule` drives the force direction (``"angle"`` mode) as

    theta_k = clip(bias + lateral_gain L_k + A_k w(omega t_k), -pi/2, pi/2),
    A_k = clip(amplitude + swing_boost max(0, 1 - v_x / slow_speed), 0, pi/2),
    L_k = (S_+ - S_-) / (S_+ + S_- + 1e-9),

with w the triangle wave, t_k the midpoint of control interval k, v_x the intruder's observed
velocity along x, and S_+ and S_- the observed grain-grain contact forces in the three sectors
on the +y and the -y side of the intruder (sectors 1-3 and 5-7 of the eight; 0 is ahead). The
swing grows when the intruder slows, the "push straight while moving, swing hard when stuck"
gait; the lateral term steers by the imbalance of the load on the two flanks (its sign is
tuned). With ``swing_boost = lateral_gain = 0`` the rule is the open-loop triangle, so the
family contains the open-loop bar.

``search`` tunes the six gains with the leaderboard's CMA-ES search
(:func:`agents.rl.leaderboard.tune`) on the training packings under every packing fraction of
the task, the same design as the robust open loop's search, started from that search's best
schedule (zero gains). ``evaluate`` replays the tuned rule on the validation packings under each
packing fraction (rows keyed like the headroom study's, so the two pair by packing), and
``report`` prints its paired gain over the robust open loop.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..common.outputs import append_rows, read_rows
from .leaderboard import SearchFamily, episode_row, run_episodes, tune

ROOT = Path(__file__).resolve().parents[2]
SEARCH_DIR = ROOT / "docs" / "unknown_medium_search" / "feedback_rule"
EPISODES_CSV = ROOT / "docs" / "unknown_medium_headroom_episodes.csv"
POLICY = "feedback_rule"
BAR = "tuned_mixture"
HALF_PI = 0.5 * math.pi

#: The search box of the six gains (omega and slow_speed on a log scale).
RULE_BOUNDS = {
    "omega": (40.0, 500.0),  # rad/s, as the schedules' box
    "amplitude": (0.0, HALF_PI),
    "bias": (-math.pi / 6.0, math.pi / 6.0),
    "swing_boost": (0.0, HALF_PI),
    "slow_speed": (0.005, 0.2),  # m/s
    "lateral_gain": (-math.pi / 6.0, math.pi / 6.0),
}
LOG_SCALE = ("omega", "slow_speed")
#: The flank sectors of the observation's eight (sector 0 centred on +x, counter-clockwise).
UPPER_SECTORS = (1, 2, 3)
LOWER_SECTORS = (5, 6, 7)


@dataclass(frozen=True)
class FeedbackRule:
    """The rule of the module docstring; angles in rad, omega in rad/s, slow_speed in m/s."""

    omega: float
    amplitude: float
    bias: float = 0.0
    swing_boost: float = 0.0
    slow_speed: float = 0.05
    lateral_gain: float = 0.0
    waveform: str = "triangle"  # read by the leaderboard's episode rows

    def __post_init__(self) -> None:
        for name, (lo, hi) in RULE_BOUNDS.items():
            v = float(getattr(self, name))
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{name} = {v!r}: must be a finite number in [{lo:g}, {hi:g}]")

    def angles(self, k: int, obs: np.ndarray, control_interval: float,
               velocity_scale: float, offset: int = 0) -> np.ndarray:  # fmt: skip
        """theta (rad) for control interval k of every env, from their observations (rows of
        the ``"angle"`` mode's observation; ``offset`` 1 when x is part of it)."""
        from undulate_env.schedules import waveform_value

        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        vx = obs[:, offset + 1] * velocity_scale
        sectors = obs[:, offset + 7 : offset + 15]
        up = sectors[:, list(UPPER_SECTORS)].sum(axis=1)
        down = sectors[:, list(LOWER_SECTORS)].sum(axis=1)
        lateral = (up - down) / (up + down + 1e-9)
        slow = np.maximum(0.0, 1.0 - vx / self.slow_speed)
        swing = np.clip(self.amplitude + self.swing_boost * slow, 0.0, HALF_PI)
        t = (k + 0.5) * control_interval
        w = waveform_value(self.waveform, self.omega * t)
        return np.clip(self.bias + self.lateral_gain * lateral + swing * w, -HALF_PI, HALF_PI)

    def label(self) -> str:
        return (f"rule_w{self.omega:.4g}_A{math.degrees(self.amplitude):.3g}"
                f"_b{math.degrees(self.bias):.3g}_boost{math.degrees(self.swing_boost):.3g}"
                f"_v{self.slow_speed:.3g}_lat{math.degrees(self.lateral_gain):.3g}")  # fmt: skip

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeedbackRule:
        return cls(**{k: d[k] for k in (*RULE_BOUNDS, "waveform") if k in d})


def rule_from_params(params: Mapping[str, float]) -> FeedbackRule:
    """The rule at ``u_<gain>`` in [0, 1] (clipped) for every gain of :data:`RULE_BOUNDS`."""
    vals = {}
    for name, (lo, hi) in RULE_BOUNDS.items():
        u = min(max(float(params[f"u_{name}"]), 0.0), 1.0)
        if name in LOG_SCALE:
            vals[name] = math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        else:
            vals[name] = lo + u * (hi - lo)
    return FeedbackRule(**vals)


def params_of_schedule(schedule: Any, slow_speed: float = 0.05) -> dict[str, float]:
    """The box point of the rule that is ``schedule`` (a triangle) with zero gains."""
    lo, hi = RULE_BOUNDS["omega"]
    out = {"u_omega": (math.log(schedule.omega) - math.log(lo)) / (math.log(hi) - math.log(lo))}
    for name, value in (("amplitude", schedule.amplitude), ("bias", schedule.bias),
                        ("swing_boost", 0.0), ("lateral_gain", 0.0)):  # fmt: skip
        lo, hi = RULE_BOUNDS[name]
        out[f"u_{name}"] = (value - lo) / (hi - lo)
    lo, hi = RULE_BOUNDS["slow_speed"]
    out["u_slow_speed"] = (math.log(slow_speed) - math.log(lo)) / (math.log(hi) - math.log(lo))
    return {k: float(min(max(v, 0.0), 1.0)) for k, v in out.items()}


def play_rule(rule: FeedbackRule, packings: list[int],
              env_kwargs: dict[str, Any]) -> list[dict[str, Any]]:  # fmt: skip
    """One episode of ``rule`` on each of ``packings`` (one batched vector env); the summaries."""

    def actions(task, k: int, obs: np.ndarray) -> np.ndarray:
        if task.action_mode != "angle":
            raise ValueError(f"action_mode = {task.action_mode!r}: the rule needs 'angle'")
        offset = 0 if task.exclude_current_positions_from_observation else 1
        th = rule.angles(k, obs, task.control_interval, task.velocity_scale, offset)
        return (th / HALF_PI).astype(np.float32)[:, None]

    return run_episodes(actions, packings, env_kwargs)


#: The default start: the open-loop triangle at 300 rad/s and 25 deg, no corrections.
RULE_X0 = {"u_omega": 0.8, "u_amplitude": 0.28, "u_bias": 0.5, "u_swing_boost": 0.0,
           "u_slow_speed": 0.6, "u_lateral_gain": 0.5}  # fmt: skip
RULE_FAMILY = SearchFamily(name="feedback_rule", x0=RULE_X0, policy=rule_from_params,
                           play=play_rule)  # fmt: skip


def task_conditions() -> list[dict[str, Any]]:
    """The v1 keywords of each medium of the unknown-medium task (its observation reference)."""
    from undulate_env import UNKNOWN_MEDIUM_PACKING_FRACTIONS
    from undulate_env.unknown_medium import PACKING_FRACTION_REFERENCE

    return [{"packing_fraction": float(p), "packing_fraction_reference": PACKING_FRACTION_REFERENCE}
            for p in UNKNOWN_MEDIUM_PACKING_FRACTIONS]  # fmt: skip


def search(out: str | Path = SEARCH_DIR, *, trials: int = 24, start: str | Path | None = None,
           packings: Sequence[int] = (0, 1, 2, 3), seed: int = 0,
           verbose: bool = True) -> dict[str, Any]:  # fmt: skip
    """Tune the six gains on the mixture of media (resumable); ``start``: a schedule search's
    ``best.json`` whose schedule is the starting point (zero gains)."""
    x0 = None
    if start is not None:
        from undulate_env.schedules import Schedule

        sched = Schedule.from_dict(json.loads(Path(start).read_text())["schedule"])
        if sched.waveform != "triangle":
            raise ValueError(f"{start}: the rule's waveform is the triangle, got {sched.waveform}")
        x0 = params_of_schedule(sched)
    return tune(out, trials=trials, packings=packings, workers=0, seed=seed, verbose=verbose,
                conditions=task_conditions(), family=RULE_FAMILY, x0=x0)  # fmt: skip


def evaluate(search_dir: str | Path = SEARCH_DIR, *, packings: Sequence[int] = tuple(range(8, 24)),
             csv: str | Path = EPISODES_CSV, verbose: bool = True) -> int:  # fmt: skip
    """Replay the search's best rule under each medium on ``packings`` (resumed by key); the
    number of episodes played."""
    from .medium_headroom import FIELDS, row_key

    if any(int(p) >= 100 for p in packings):
        raise ValueError("packings: 100-163 are the test packings; validation is 8-23")
    rule = FeedbackRule.from_dict(json.loads((Path(search_dir) / "best.json").read_text())
                                  ["schedule"])  # fmt: skip
    have = {row_key(r) for r in read_rows(csv)}
    played = 0
    for cond in task_conditions():
        phi = cond["packing_fraction"]
        todo = [int(p) for p in packings if (POLICY, f"{phi:g}", str(int(p))) not in have]
        if not todo:
            continue
        summaries = play_rule(rule, todo, cond)
        rows = [{**episode_row(POLICY, "feedback_rule", rule, s), "packing_fraction": phi}
                for s in summaries]  # fmt: skip
        append_rows(csv, rows, FIELDS, row_key)
        played += len(rows)
        if verbose:
            print(f"{POLICY} phi = {phi:g}: mean return "
                  f"{np.mean([r['return'] for r in rows]):.4f} on {len(rows)} packings", flush=True)
    return played


def gain_over_bar(rows: Sequence[Mapping[str, Any]], policy: str = POLICY,
                  bar: str = BAR) -> dict[str, tuple[float, float, int]]:  # fmt: skip
    """``{medium: (mean, 95% t half-width, pairs)}`` of ``policy``'s paired gain over ``bar``,
    per packing fraction and ``"pooled"``."""
    from .medium_headroom import conditions, paired_gain

    phis = conditions()
    out = {f"{p:g}": paired_gain(rows, [(policy, p)], [(bar, p)]) for p in phis}
    out["pooled"] = paired_gain(rows, [(policy, p) for p in phis], [(bar, p) for p in phis])
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.rl.feedback_rule",
                                description=__doc__.split("\n\n")[1].strip())  # fmt: skip
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("search", help="tune the six gains on the mixture of media")
    s.add_argument("--out", default=str(SEARCH_DIR))
    s.add_argument("--trials", type=int, default=24)
    s.add_argument("--start", default=None, help="a schedule search's best.json (zero gains)")
    s.add_argument("--seed", type=int, default=0)
    e = sub.add_parser("evaluate", help="replay the tuned rule on the validation packings")
    e.add_argument("--search", default=str(SEARCH_DIR))
    e.add_argument("--csv", default=str(EPISODES_CSV))
    e.add_argument("--packings", type=int, nargs="+", default=list(range(8, 24)))
    r = sub.add_parser("report", help="the paired gain over the robust open loop")
    r.add_argument("--csv", default=str(EPISODES_CSV))
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.cmd == "search":
        best = search(args.out, trials=args.trials, start=args.start, seed=args.seed)
        print(json.dumps(best, indent=2))
    elif args.cmd == "evaluate":
        evaluate(args.search, packings=args.packings, csv=args.csv)
    else:
        for phi, (m, h, n) in gain_over_bar(read_rows(args.csv)).items():
            print(f"{phi:>7}: {m:+.4f} +- {h:.4f} ({n} pairs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
