"""A clairvoyant model-predictive oracle and a dither probe around an open-loop schedule.

Both branch the simulation: a :class:`Branch` is an independent copy of a running episode (the
DEM state, :meth:`dem_core.Simulation.copy`, and the env's episode bookkeeping), stepped exactly
as ``GranularIntruderEnv.step`` steps the env, so a branch continued with the env's actions
reproduces the env's episode bit for bit.

**The oracle** (:func:`oracle_episode`) plays a base schedule (the bar) in the env's ``"angle"``
mode and, every ``commit`` control intervals, tries each of its candidate corrections
(:class:`Correction`: a change of the schedule's bias and a factor on its swing, held for the
horizon) on its own branch for ``horizon`` intervals, and keeps the branch whose *running
ratio* at the horizon's end is the highest (the first one on a tie; the uncorrected schedule is
candidate 0). The running ratio R_t = F0 (x_t - x_0) / (W+_t + P0 t) is the episode's return
so far, so near the end of the episode (where the horizon is cut at the time cap) the rule
maximises the return itself. The kept branch *is* the episode: its first ``commit`` intervals
are not simulated again. Cost: ``n_candidates x horizon / commit`` env steps simulated per
real env step.

The oracle sees the future (it simulates it); no policy can do this. Its gain over the bar is an
upper bound on what reacting within an episode with these corrections can earn, and part of it
is the pick of the luckiest of several chaotic futures: :func:`null_corrections` gives
candidates that differ from the bar by 1e-5 rad, physically nothing, so their oracle's gain is
that part alone.

**The dither probe** (:func:`dither_episode`) plays the base schedule and every ``every``
intervals branches antithetic pairs of small corrections (``+d`` and ``-d`` of each dither
direction), each held for ``horizon`` intervals; it records the observation at the branch point
and each branch's running ratio after every interval of the horizon, for regressing which
direction helps on what the policy could see.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dem_core import Simulation
from undulate_env.schedules import HALF_PI, Schedule


@dataclass(frozen=True)
class Correction:
    """A change of the base schedule, held over a horizon: ``bias`` (rad) added to its bias and
    its swing multiplied by ``1 + swing`` (the result clipped to [0, pi/2])."""

    bias: float = 0.0
    swing: float = 0.0

    def apply(self, base: Schedule) -> Schedule:
        """The corrected schedule (the same omega and phase, so the waveform runs on)."""
        if self.bias == 0.0 and self.swing == 0.0:
            return base
        amp = min(max(base.amplitude * (1.0 + self.swing), 0.0), HALF_PI)
        bias = min(max(base.bias + self.bias, -HALF_PI), HALF_PI)
        return dataclasses.replace(base, amplitude=amp, bias=bias)

    def label(self) -> str:
        return f"b{math.degrees(self.bias):+.3g}deg_s{self.swing:+.3g}"


def default_corrections(bias_deg: float = 15.0, swing: float = 0.5) -> tuple[Correction, ...]:
    """The bar, then bias +-``bias_deg`` and swing x (1 +- ``swing``): straighter, harder,
    left, right."""
    b = math.radians(bias_deg)
    return (Correction(), Correction(bias=b), Correction(bias=-b), Correction(swing=swing),
            Correction(swing=-swing))  # fmt: skip


def null_corrections(n: int = 5, step: float = 1e-5) -> tuple[Correction, ...]:
    """The bar and ``n - 1`` biases of +-``step``, +-2 ``step`` ... rad: physically the same
    schedule, but chaos makes each a different future (the control of the oracle's pick)."""
    out = [Correction()]
    j = 1
    while len(out) < n:
        out.append(Correction(bias=j * step))
        if len(out) < n:
            out.append(Correction(bias=-j * step))
        j += 1
    return tuple(out)


@dataclass
class Branch:
    """An independent copy of a running episode of the single env (``"angle"`` mode)."""

    sim: Simulation
    episode: Any
    task: Any
    obs: np.ndarray
    ret: float = 0.0
    steps: int = 0
    done: bool = False
    last_info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_env(cls, env: Any, obs: np.ndarray) -> Branch:
        """A branch of ``env`` (a reset ``GranularIntruderEnv`` or a wrapper of one) at the
        observation ``obs`` it returned; the env itself is left untouched."""
        u = env.unwrapped
        if u.task.action_mode != "angle":
            raise ValueError(f"action_mode = {u.task.action_mode!r}: the oracle plays 'angle'")
        episode = copy.deepcopy(u.episode, {id(u.task): u.task})
        return cls(u.sim.copy(), episode, u.task, np.asarray(obs).copy(),
                   steps=int(u.episode.elapsed_steps))  # fmt: skip

    def copy(self) -> Branch:
        return Branch(self.sim.copy(), copy.deepcopy(self.episode, {id(self.task): self.task}),
                      self.task, self.obs.copy(), self.ret, self.steps, self.done,
                      dict(self.last_info))  # fmt: skip

    @property
    def running_ratio(self) -> float:
        """The episode's return so far, R_t = F0 (x_t - x_0) / (W+_t + P0 t) (0 before a step)."""
        return float(self.episode.running_ratio)

    def step(self, action: float) -> None:
        """One env step with the ``"angle"`` action (as ``GranularIntruderEnv.step``)."""
        if self.done:
            raise RuntimeError("Branch.step: the episode has ended")
        self.episode.apply_action(self.sim, float(action))
        self.sim.run(self.task.frame_skip)
        obs, reward, terminated, _, info = self.episode.finish(self.sim)
        self.obs = obs
        self.ret += reward
        self.steps += 1
        self.done = bool(terminated)
        self.last_info = info


def schedule_action(schedule: Schedule, k: int, dt: float) -> float:
    """The ``"angle"`` action of interval k, rounded to float32 as a Gymnasium Box action is."""
    return float(np.float32(schedule.action_at_step(k, dt)))


def _run(branch: Branch, schedule: Schedule, n: int, dt: float,
         snapshot_at: int | None = None, then: Schedule | None = None,
         switch_at: int | None = None) -> tuple[list[float], Branch | None]:  # fmt: skip
    """Step ``branch`` up to ``n`` intervals of ``schedule`` (``then`` from interval
    ``switch_at`` on; stops at termination); the running ratio after each, and a copy taken
    after ``snapshot_at`` intervals."""
    ratios: list[float] = []
    snap = None
    for j in range(n):
        if branch.done:
            break
        s = then if then is not None and switch_at is not None and j >= switch_at else schedule
        branch.step(schedule_action(s, branch.steps, dt))
        ratios.append(branch.running_ratio)
        if snapshot_at is not None and j + 1 == snapshot_at:
            snap = branch.copy()
    return ratios, snap


def episode_record(branch: Branch, max_steps: int) -> dict[str, Any]:
    """The summary of a finished branch (the env's episode summary) and its return."""
    s = branch.episode.summary(branch.sim, branch.episode.outcome_now(branch.sim))
    return {**s, "return": float(branch.ret),
            "elapsed_steps": int(branch.steps), "max_steps": int(max_steps)}  # fmt: skip


def oracle_episode(
    start: Branch, base: Schedule, corrections: Sequence[Correction], *, horizon: int,
    commit: int | None = None, max_steps: int, pick: str = "best", seed: int = 0,
    hold: int | None = None,
) -> dict[str, Any]:  # fmt: skip
    """One oracle episode from ``start`` (not modified): every ``commit`` intervals (default the
    horizon) the candidate of ``corrections`` with the highest running ratio after ``horizon``
    intervals (cut at ``max_steps``) is kept; with the single correction ``Correction()`` the
    episode is the base schedule's. Returns the episode's record, with ``decisions`` (one per
    decision point: step, observation, every candidate's ratio, the chosen index),
    ``sim_steps`` (env steps simulated) and ``wall_s``.

    ``hold`` (default: the horizon): a candidate's correction is held for ``hold``
    intervals, then the base schedule plays to the horizon's end. With ``horizon=max_steps``
    and ``commit=hold`` this is a rollout of the base schedule (Bertsekas): every candidate is
    scored by the episode's final return with the bar played after its correction, and as the
    bar's continuation is candidate 0 of the next decision, the kept return never decreases
    from one decision to the next: the oracle's return is at least the bar's.

    ``pick="random"`` is the oracle's blind control: at each decision a candidate drawn
    uniformly (NumPy generator of ``seed``) is played for the horizon, nothing else simulated."""
    if not corrections:
        raise ValueError("corrections: need at least one")
    if horizon < 1:
        raise ValueError(f"horizon: got {horizon!r}; must be >= 1")
    if pick not in ("best", "random"):
        raise ValueError(f"pick: got {pick!r}; must be 'best' or 'random'")
    commit = horizon if commit is None else int(commit)
    if not 1 <= commit <= horizon:
        raise ValueError(f"commit: got {commit!r}; must be in [1, horizon = {horizon}]")
    hold = horizon if hold is None else int(hold)
    if not commit <= hold <= horizon:
        raise ValueError(f"hold: got {hold!r}; must be in [commit = {commit}, horizon = "
                         f"{horizon}]")  # fmt: skip
    t0 = time.perf_counter()
    dt = start.task.control_interval
    scheds = [c.apply(base) for c in corrections]
    state = start.copy()
    decisions: list[dict[str, Any]] = []
    sim_steps = 0
    rng = np.random.default_rng(seed)
    while state.steps < max_steps and not state.done:
        k = state.steps
        h = min(horizon, max_steps - k)
        c = min(commit, h)
        if len(scheds) == 1 or pick == "random":  # nothing to choose: play on
            j = int(rng.integers(len(scheds))) if len(scheds) > 1 else 0
            obs, before = state.obs.tolist(), state.running_ratio
            ratios, _ = _run(state, scheds[j], c, dt)
            sim_steps += len(ratios)
            if len(scheds) > 1:
                decisions.append({"step": k, "obs": obs, "ratio_before": before,
                                  "ratios": [], "chosen": j})  # fmt: skip
            continue
        finals, kept = [], []
        for s in scheds:
            b = state.copy()
            ratios, snap = _run(b, s, h, dt, snapshot_at=c if c < h else None, then=base,
                                switch_at=hold)  # fmt: skip
            sim_steps += len(ratios)
            finals.append(ratios[-1] if ratios else b.running_ratio)
            kept.append(snap if snap is not None else b)
        best = int(np.argmax(finals))  # the first maximum: the bar wins ties
        decisions.append({"step": k, "obs": state.obs.tolist(), "ratio_before":
                          state.running_ratio, "ratios": finals, "chosen": best})  # fmt: skip
        state = kept[best]
    rec = episode_record(state, max_steps)
    rec.update(decisions=decisions, sim_steps=sim_steps, wall_s=time.perf_counter() - t0)
    return rec


def dither_episode(
    start: Branch, base: Schedule, dithers: Sequence[Correction], *, every: int, horizon: int,
    max_steps: int,
) -> dict[str, Any]:  # fmt: skip
    """The base schedule's episode from ``start`` (not modified), with a probe every ``every``
    intervals: for each dither d of ``dithers``, branches playing ``+d`` and ``-d`` for
    ``horizon`` intervals (cut at ``max_steps``; ``horizon <= every``). Returns the base
    episode's record with ``probes``: per probe its step, observation, the running ratio and
    charged energy before, and the ratios after each interval of the horizon, of the base
    (``base``) and of every branch (``plus`` / ``minus``, one list per dither)."""
    if not 1 <= horizon <= every:
        raise ValueError(f"horizon: got {horizon!r}; must be in [1, every = {every}]")
    t0 = time.perf_counter()
    dt = start.task.control_interval
    state = start.copy()
    probes: list[dict[str, Any]] = []
    sim_steps = 0
    while state.steps < max_steps and not state.done:
        k = state.steps
        h = min(horizon, max_steps - k)
        probe: dict[str, Any] = {"step": k, "obs": state.obs.tolist(),
                                 "ratio_before": state.running_ratio,
                                 "energy_before": float(state.episode.charged_energy),
                                 "plus": [], "minus": []}  # fmt: skip
        for d in dithers:
            for sign, key in ((1.0, "plus"), (-1.0, "minus")):
                b = state.copy()
                ratios, _ = _run(b, Correction(sign * d.bias, sign * d.swing).apply(base), h, dt)
                sim_steps += len(ratios)
                probe[key].append(ratios)
        ratios, _ = _run(state, base, h, dt)
        probe["base"] = ratios
        probe["energy_after"] = float(state.episode.charged_energy)
        rest, _ = _run(state, base, min(every, max_steps - k) - h, dt)
        sim_steps += len(ratios) + len(rest)
        probes.append(probe)
    rec = episode_record(state, max_steps)
    rec.update(probes=probes, sim_steps=sim_steps, wall_s=time.perf_counter() - t0)
    return rec


__all__ = ["Branch", "Correction", "default_corrections", "dither_episode", "episode_record",
           "null_corrections", "oracle_episode", "schedule_action"]  # fmt: skip
