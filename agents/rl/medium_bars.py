"""Bars a learner must clear on the unknown-medium and unknown-force tasks: a wider open loop
and a closed-loop rule.

    python -m agents.rl.medium_bars search --bar feedback_rule [--trials 24] [--start BEST.json]
                                           [--task unknown_medium | unknown_force]
    python -m agents.rl.medium_bars evaluate --bar feedback_rule [--task ...]
    python -m agents.rl.medium_bars report [--task ...]

On ``GranularIntruderUnknownMedium-v0`` the robust open loop (one schedule tuned on the mixture
of media, :mod:`agents.rl.medium_headroom`) is not the only thing a learner has to beat. Two
further bars, each a small family tuned with the leaderboard's CMA-ES search
(:func:`agents.rl.leaderboard.tune`) on the training packings under every packing fraction of
the task, the same design and budget as the robust open loop's search, started from that
search's best schedule:

* ``harmonics`` (:class:`HarmonicSchedule`, seven parameters): a wider open loop, the force
  direction as a bias plus three harmonics,

      theta(t) = clip(bias + a1 sin(omega t) + a2 sin(2 omega t + p2) + a3 sin(3 omega t + p3)),

  clipped to [-pi/2, pi/2]. Its start from a triangle is the triangle's Fourier series cut
  after the third harmonic (a1 = 8A/pi^2, a3 = a1/9, p3 = pi); from a sine it is the sine
  itself (a1 = A, a2 = a3 = 0, the phases at the middle of their box).
* ``feedback_rule`` (:class:`FeedbackRule`, six gains): a closed loop that reads the
  observation,

      theta_k = clip(bias + lateral_gain L_k + A_k w(omega t_k), -pi/2, pi/2),
      A_k = clip(amplitude + swing_boost max(0, 1 - v_x / slow_speed), 0, pi/2),
      L_k = (S_+ - S_-) / (S_+ + S_- + 1e-9),

  with w the start's waveform (the triangle or the sine wave; it is not searched), t_k the
  midpoint of control interval k, v_x the intruder's observed
  velocity along x, and S_+ and S_- the observed grain-grain contact forces in the three sectors
  on the +y and the -y side of the intruder (sectors 1-3 and 5-7 of the eight; 0 is ahead). The
  swing grows when the intruder slows ("push straight while moving, swing hard when stuck"); the
  lateral term steers by the imbalance of the load on the two flanks (its sign is tuned). With
  ``swing_boost = lateral_gain = 0`` the rule is the open-loop schedule, so the family contains
  the robust open loop.

* ``feedback_gains`` (three gains): the rule's ``swing_boost``, ``slow_speed`` and
  ``lateral_gain`` alone, on the robust open loop itself, which is the search's trial 0: what
  the two sensed corrections add to the schedule a learner starts from.

``evaluate`` replays a bar's best on the validation packings under each packing fraction; its
rows go to the headroom study's episodes CSV (policy = the bar's name, keyed like that study's
rows, so the two pair by medium and packing), and ``report`` prints each bar's paired gain over
the robust open loop.

``--task unknown_force`` builds the same bars on ``GranularIntruderUnknownForce-v0`` (phi =
0.80, F0 drawn from 0.5, 0.8, 1.5 N, observed forces in units of 0.8 N; the force headroom study
:mod:`agents.rl.force_headroom`): the searches play every training packing under every force of
the registered task (v1 with its F0 and the task's observation unit), start by default from that
study's robust schedule (``docs/force_search/mixture/best.json``, a sine), and live in
``docs/force_search/<bar>/``; ``evaluate`` writes its rows to
``docs/unknown_force_headroom_episodes.csv`` (keyed by F0) and ``report`` pairs them with
``tuned_force_mixture``. See :data:`TASKS`.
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

from undulate_env.schedules import HALF_PI, SEARCH_BOUNDS

from ..common.outputs import read_rows
from .leaderboard import SearchFamily, play_schedule, run_episodes, tune

ROOT = Path(__file__).resolve().parents[2]
SEARCH_ROOT = ROOT / "docs" / "unknown_medium_search"
EPISODES_CSV = ROOT / "docs" / "unknown_medium_headroom_episodes.csv"
TRAIN_PACKINGS = (0, 1, 2, 3)
VALIDATION = tuple(range(8, 24))


def _from_box(u: float, lo: float, hi: float, log: bool = False) -> float:
    u = min(max(float(u), 0.0), 1.0)
    if log:
        return math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
    return lo + u * (hi - lo)


def _to_box(v: float, lo: float, hi: float, log: bool = False) -> float:
    u = ((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if log
         else (v - lo) / (hi - lo))  # fmt: skip
    return float(min(max(u, 0.0), 1.0))


def _check_box(obj: Any, bounds: Mapping[str, tuple[float, float]]) -> None:
    for name, (lo, hi) in bounds.items():
        v = float(getattr(obj, name))
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"{name} = {v!r}: must be a finite number in [{lo:g}, {hi:g}]")


# ------------------------------------------------------------------------------ harmonics
#: The harmonic family's box (omega on a log scale; phases in rad).
HARMONIC_BOUNDS = {
    "omega": SEARCH_BOUNDS["omega"],
    "bias": SEARCH_BOUNDS["bias"],
    "a1": SEARCH_BOUNDS["amplitude"],
    "a2": (0.0, math.pi / 4.0),
    "p2": (0.0, 2.0 * math.pi),
    "a3": (0.0, math.pi / 4.0),
    "p3": (0.0, 2.0 * math.pi),
}


@dataclass(frozen=True)
class HarmonicSchedule:
    """theta(t) = clip(bias + a1 sin(w t) + a2 sin(2 w t + p2) + a3 sin(3 w t + p3)); rad."""

    omega: float
    bias: float = 0.0
    a1: float = 0.0
    a2: float = 0.0
    p2: float = 0.0
    a3: float = 0.0
    p3: float = 0.0

    def __post_init__(self) -> None:
        _check_box(self, HARMONIC_BOUNDS)

    # the leaderboard's episode rows read these four
    waveform = "harmonics"

    @property
    def amplitude(self) -> float:
        return self.a1

    def angle(self, t: float | np.ndarray) -> np.ndarray:
        """theta (rad) at times t."""
        wt = self.omega * np.asarray(t, dtype=np.float64)
        th = (self.bias + self.a1 * np.sin(wt) + self.a2 * np.sin(2 * wt + self.p2)
              + self.a3 * np.sin(3 * wt + self.p3))  # fmt: skip
        return np.clip(th, -HALF_PI, HALF_PI)

    def action_at_step(self, k: int, control_interval: float) -> float:
        """The ``"angle"``-mode action for control interval k, the angle at its midpoint (as
        :meth:`undulate_env.schedules.Schedule.action_at_step`)."""
        return float(self.angle((k + 0.5) * control_interval)) / HALF_PI

    @classmethod
    def of_triangle(cls, omega: float, amplitude: float, bias: float = 0.0) -> HarmonicSchedule:
        """The triangle wave's Fourier series cut after its third harmonic."""
        a1 = 8.0 * amplitude / math.pi**2
        return cls(omega=omega, bias=bias, a1=a1, a3=a1 / 9.0, p3=math.pi)

    @classmethod
    def of_base(cls, omega: float, amplitude: float, bias: float = 0.0,
                waveform: str = "triangle") -> HarmonicSchedule:  # fmt: skip
        """The family's member nearest the base schedule: the triangle's series
        (:meth:`of_triangle`), or the sine itself (a1 = A, a2 = a3 = 0; the phases, which then
        do not matter, at the middle of their box, where the search can move them either way)."""
        if waveform == "triangle":
            return cls.of_triangle(omega, amplitude, bias)
        if waveform == "sine":
            return cls(omega=omega, bias=bias, a1=amplitude, p2=math.pi, p3=math.pi)
        raise ValueError(f"waveform = {waveform!r}: the bars start from a sine or a triangle")

    def label(self) -> str:
        return (f"harmonics_w{self.omega:.4g}_b{math.degrees(self.bias):.3g}"
                f"_a{math.degrees(self.a1):.3g}/{math.degrees(self.a2):.3g}"
                f"/{math.degrees(self.a3):.3g}")  # fmt: skip

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> HarmonicSchedule:
        return cls(**{k: d[k] for k in HARMONIC_BOUNDS if k in d})


def harmonics_from_params(params: Mapping[str, float]) -> HarmonicSchedule:
    """The schedule at ``u_<name>`` in [0, 1] (clipped) for every name of the box."""
    return HarmonicSchedule(**{n: _from_box(params[f"u_{n}"], lo, hi, n == "omega")
                               for n, (lo, hi) in HARMONIC_BOUNDS.items()})  # fmt: skip


def params_of_harmonics(s: HarmonicSchedule) -> dict[str, float]:
    return {f"u_{n}": _to_box(getattr(s, n), lo, hi, n == "omega")
            for n, (lo, hi) in HARMONIC_BOUNDS.items()}  # fmt: skip


# ------------------------------------------------------------------------------ feedback rule
#: The rule's box (omega and slow_speed on a log scale).
RULE_BOUNDS = {
    "omega": SEARCH_BOUNDS["omega"],  # rad/s; these three: the schedules' box
    "amplitude": SEARCH_BOUNDS["amplitude"],
    "bias": SEARCH_BOUNDS["bias"],
    "swing_boost": (0.0, HALF_PI),
    "slow_speed": (0.005, 0.2),  # m/s
    "lateral_gain": (-math.pi / 6.0, math.pi / 6.0),
}
RULE_LOG = ("omega", "slow_speed")
#: The rule's waveforms: those of the robust schedules it starts from.
RULE_WAVEFORMS = ("triangle", "sine")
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
    waveform: str = "triangle"  # w: "triangle" or "sine" (read by the episode rows too)

    def __post_init__(self) -> None:
        _check_box(self, RULE_BOUNDS)
        if self.waveform not in RULE_WAVEFORMS:
            raise ValueError(f"waveform = {self.waveform!r}: must be one of {RULE_WAVEFORMS}")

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
        w = waveform_value(self.waveform, self.omega * (k + 0.5) * control_interval)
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


def rule_from_params(params: Mapping[str, float], waveform: str = "triangle") -> FeedbackRule:
    """The rule at ``u_<gain>`` in [0, 1] (clipped) for every gain of :data:`RULE_BOUNDS`, on
    ``waveform``."""
    return FeedbackRule(**{n: _from_box(params[f"u_{n}"], lo, hi, n in RULE_LOG)
                           for n, (lo, hi) in RULE_BOUNDS.items()},
                        waveform=waveform)  # fmt: skip


def params_of_rule(rule: FeedbackRule) -> dict[str, float]:
    return {f"u_{n}": _to_box(getattr(rule, n), lo, hi, n in RULE_LOG)
            for n, (lo, hi) in RULE_BOUNDS.items()}  # fmt: skip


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


# ------------------------------------------------------------------------------ the bars
@dataclass(frozen=True)
class Bar:
    """A bar: its search family (at the default start, a triangle), its type, its start and its
    family from a base schedule ``(omega, amplitude, bias, waveform)``."""

    family: SearchFamily
    kind: type
    start: Any  # (omega, amplitude, bias, waveform) -> the box point where the search starts
    family_at: Any  # (omega, amplitude, bias, waveform) -> the family searched from that start
    on_start: bool = False  # the family is built on the start's open loop (it must be given)


#: The feedback gains alone: the rule on a fixed open loop.
GAINS = ("swing_boost", "slow_speed", "lateral_gain")


def gains_rule(params: Mapping[str, float], omega: float, amplitude: float,
               bias: float, waveform: str = "triangle") -> FeedbackRule:  # fmt: skip
    """The rule on the open-loop schedule (omega, amplitude, bias, waveform) with the gains at
    ``u_<gain>`` in [0, 1] for the gains of :data:`GAINS`."""
    return FeedbackRule(omega=omega, amplitude=amplitude, bias=bias, waveform=waveform,
                        **{n: _from_box(params[f"u_{n}"], *RULE_BOUNDS[n], n in RULE_LOG)
                           for n in GAINS})  # fmt: skip


def gains_start(omega: float, amplitude: float, bias: float,
                waveform: str = "triangle") -> dict[str, float]:  # fmt: skip
    p = params_of_rule(FeedbackRule(omega=omega, amplitude=amplitude, bias=bias,
                                    waveform=waveform))  # fmt: skip
    return {f"u_{n}": p[f"u_{n}"] for n in GAINS}


def gains_family(omega: float, amplitude: float, bias: float,
                 waveform: str = "triangle") -> SearchFamily:  # fmt: skip
    from functools import partial

    return SearchFamily(name="feedback_gains", x0=gains_start(omega, amplitude, bias, waveform),
                        policy=partial(gains_rule, omega=omega, amplitude=amplitude, bias=bias,
                                       waveform=waveform), play=play_rule)  # fmt: skip


def _rule_start(omega: float, amplitude: float, bias: float,
                waveform: str = "triangle") -> dict[str, float]:  # fmt: skip
    return params_of_rule(FeedbackRule(omega=omega, amplitude=amplitude, bias=bias,
                                       waveform=waveform))  # fmt: skip


def _rule_family(omega: float, amplitude: float, bias: float,
                 waveform: str = "triangle") -> SearchFamily:  # fmt: skip
    """The six gains on ``waveform`` (the start's, not searched)."""
    from functools import partial

    return SearchFamily(name="feedback_rule", x0=_rule_start(omega, amplitude, bias, waveform),
                        policy=partial(rule_from_params, waveform=waveform),
                        play=play_rule)  # fmt: skip


def _harmonics_start(omega: float, amplitude: float, bias: float,
                     waveform: str = "triangle") -> dict[str, float]:  # fmt: skip
    return params_of_harmonics(HarmonicSchedule.of_base(omega, amplitude, bias, waveform))


def _harmonics_family(*_: Any) -> SearchFamily:
    return BARS["harmonics"].family  # one family for every start


BARS = {
    "feedback_rule": Bar(
        SearchFamily(name="feedback_rule", x0=_rule_start(300.0, 0.45, 0.0),
                     policy=rule_from_params, play=play_rule),
        FeedbackRule, _rule_start, _rule_family),
    "harmonics": Bar(
        SearchFamily(name="harmonics", x0=_harmonics_start(300.0, 0.45, 0.0),
                     policy=harmonics_from_params, play=play_schedule),
        HarmonicSchedule, _harmonics_start, _harmonics_family),
    # the three feedback gains on the robust open loop, which is trial 0 of the search
    "feedback_gains": Bar(gains_family(300.0, 0.45, 0.0), FeedbackRule, gains_start,
                          gains_family, on_start=True),
}  # fmt: skip


def _bar(name: str) -> Bar:
    if name not in BARS:
        raise ValueError(f"bar = {name!r}: must be one of {sorted(BARS)}")
    return BARS[name]


# ------------------------------------------------------------------------------ the tasks
@dataclass(frozen=True)
class BarTask:
    """A task the bars are built on: where its searches and episode rows live, the robust open
    loop they are paired with, and the rows' column that names an episode's medium."""

    search_root: Path  # a bar's search: search_root / <bar>
    episodes_csv: Path  # the headroom study's episodes CSV
    robust: str  # the robust open loop's policy in those rows
    key: str  # the rows' column of the medium: "packing_fraction" or "F0"
    start: Path | None = None  # the default --start (the robust schedule's best.json)


TASKS = {
    "unknown_medium": BarTask(SEARCH_ROOT, EPISODES_CSV, "tuned_mixture", "packing_fraction"),
    "unknown_force": BarTask(ROOT / "docs" / "force_search",
                             ROOT / "docs" / "unknown_force_headroom_episodes.csv",
                             "tuned_force_mixture", "F0",
                             ROOT / "docs" / "force_search" / "mixture" / "best.json"),
}  # fmt: skip


def _task(name: str) -> BarTask:
    if name not in TASKS:
        raise ValueError(f"task = {name!r}: must be one of {sorted(TASKS)}")
    return TASKS[name]


def task_conditions(task: str = "unknown_medium") -> list[dict[str, Any]]:
    """The v1 keywords of each medium of the task (with its observation references), in the
    order of the task's draw: for ``unknown_medium`` the packing fractions, for
    ``unknown_force`` the (packing fraction, F0) pairs of the registered
    ``GranularIntruderUnknownForce-v0`` with its fixed unit of the observed forces."""
    _task(task)
    if task == "unknown_force":
        import gymnasium as gym

        from undulate_env import UNKNOWN_FORCE_ENV_ID
        from undulate_env.unknown_medium import medium_tasks

        return [{"packing_fraction": t.packing_fraction, "F0": t.F0,
                 "packing_fraction_reference": t.packing_fraction_reference,
                 "observation_force_reference": t.observation_force_reference}
                for t in medium_tasks(**gym.spec(UNKNOWN_FORCE_ENV_ID).kwargs)]  # fmt: skip
    from undulate_env import UNKNOWN_MEDIUM_PACKING_FRACTIONS
    from undulate_env.unknown_medium import PACKING_FRACTION_REFERENCE

    return [{"packing_fraction": float(p), "packing_fraction_reference": PACKING_FRACTION_REFERENCE}
            for p in UNKNOWN_MEDIUM_PACKING_FRACTIONS]  # fmt: skip


def task_values(task: str = "unknown_medium") -> tuple[float, ...]:
    """The task's media as the values of its rows' column (:attr:`BarTask.key`)."""
    return tuple(float(c[_task(task).key]) for c in task_conditions(task))


def start_schedule(path: str | Path):
    """The base schedule of a schedule search's ``best.json`` (a sine or a triangle, phase 0)."""
    from undulate_env.schedules import Schedule

    sched = Schedule.from_dict(json.loads(Path(path).read_text())["schedule"])
    if sched.waveform not in RULE_WAVEFORMS or sched.phase != 0.0:
        raise ValueError(f"{path}: the bars start from a sine or a triangle of phase 0, got "
                         f"{sched.waveform} (phase {sched.phase:g})")  # fmt: skip
    return sched


def search(bar: str, out: str | Path | None = None, *, trials: int = 24,
           start: str | Path | None = None, packings: Sequence[int] = TRAIN_PACKINGS,
           seed: int = 0, verbose: bool = True,
           task: str = "unknown_medium") -> dict[str, Any]:  # fmt: skip
    """Tune ``bar`` on the mixture of the task's media (resumable; default folder the task's
    ``search_root/<bar>``, e.g. ``docs/unknown_medium_search/<bar>``); ``start``: a schedule
    search's ``best.json`` whose schedule (a sine or a triangle) is the starting point (default
    the task's, :attr:`BarTask.start`: none for ``unknown_medium``, the robust schedule for
    ``unknown_force``)."""
    b, t = _bar(bar), _task(task)
    start = t.start if start is None else start
    x0 = None
    family = b.family
    if start is not None:
        s = start_schedule(start)
        base = (s.omega, s.amplitude, s.bias, s.waveform)
        x0, family = b.start(*base), b.family_at(*base)
    elif b.on_start:
        raise ValueError(f"bar = {bar!r}: give --start (the open loop its gains act on)")
    return tune(t.search_root / bar if out is None else out, trials=trials, packings=packings,
                workers=0, seed=seed, verbose=verbose, conditions=task_conditions(task),
                family=family, x0=x0, try_start=b.on_start)  # fmt: skip


def evaluate(bar: str, search_dir: str | Path | None = None, *,
             packings: Sequence[int] = VALIDATION, csv: str | Path | None = None,
             verbose: bool = True, task: str = "unknown_medium") -> int:  # fmt: skip
    """Replay ``bar``'s best under each medium of the task on ``packings`` into ``csv``
    (default the task's episodes CSV; resumed by key); the number of episodes played."""
    from .medium_headroom import refuse_test_packings, replay

    b, t = _bar(bar), _task(task)
    refuse_test_packings(packings)
    where = Path(t.search_root / bar if search_dir is None else search_dir)
    policy = b.kind.from_dict(json.loads((where / "best.json").read_text())["schedule"])
    return replay([(bar, bar, policy, b.family.play)], task_conditions(task), packings=packings,
                  csv=t.episodes_csv if csv is None else csv, verbose=verbose)  # fmt: skip


def report_lines(rows: Sequence[Mapping[str, Any]], task: str = "unknown_medium") -> list[str]:
    """Each bar with rows: its paired gain over the task's robust open loop, per medium and
    pooled (mean +- 95% t half-width, pairs)."""
    from .medium_headroom import gain_over_robust

    t = _task(task)
    out = []
    for bar in BARS:
        if not any(r["policy"] == bar for r in rows):
            continue
        gains = gain_over_robust(rows, bar, task_values(task), key=t.key, robust=t.robust)
        for value, (m, h, n) in gains.items():
            out.append(f"{bar} {value:>7}: {m:+.4f} +- {h:.4f} ({n} pairs)")
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.rl.medium_bars",
                                description=__doc__.split("\n\n")[1].strip())  # fmt: skip
    sub = p.add_subparsers(dest="cmd", required=True)
    tasks = {"choices": sorted(TASKS), "default": "unknown_medium",
             "help": "unknown_medium (default) or unknown_force"}  # fmt: skip
    s = sub.add_parser("search", help="tune a bar on the mixture of media")
    s.add_argument("--bar", required=True, choices=sorted(BARS))
    s.add_argument("--task", **tasks)
    s.add_argument("--out", default=None,
                   help="default docs/unknown_medium_search/<bar> (unknown_force: "
                        "docs/force_search/<bar>)")  # fmt: skip
    s.add_argument("--trials", type=int, default=24)
    s.add_argument("--start", default=None,
                   help="a schedule search's best.json (a sine or a triangle; unknown_force: "
                        "default docs/force_search/mixture/best.json)")  # fmt: skip
    s.add_argument("--seed", type=int, default=0)
    e = sub.add_parser("evaluate", help="replay a bar's best on the validation packings")
    e.add_argument("--bar", required=True, choices=sorted(BARS))
    e.add_argument("--task", **tasks)
    e.add_argument("--search", default=None, help="default the search's --out")
    e.add_argument("--csv", default=None,
                   help=f"default {EPISODES_CSV.relative_to(ROOT)} (unknown_force: "
                        f"{TASKS['unknown_force'].episodes_csv.relative_to(ROOT)})")  # fmt: skip
    e.add_argument("--packings", type=int, nargs="+", default=list(VALIDATION))
    r = sub.add_parser("report", help="each bar's paired gain over the robust open loop")
    r.add_argument("--task", **tasks)
    r.add_argument("--csv", default=None, help="default the task's episodes CSV")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.cmd == "search":
        best = search(args.bar, args.out, trials=args.trials, start=args.start, seed=args.seed,
                      task=args.task)  # fmt: skip
        print(json.dumps(best, indent=2))
    elif args.cmd == "evaluate":
        evaluate(args.bar, args.search, packings=args.packings, csv=args.csv, task=args.task)
    else:
        csv = _task(args.task).episodes_csv if args.csv is None else args.csv
        lines = report_lines(read_rows(csv), args.task)
        print("\n".join(lines) if lines else f"{csv}: no rows of {', '.join(BARS)} yet")
    return 0


if __name__ == "__main__":
    sys.exit(main())
