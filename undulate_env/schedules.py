"""Open-loop force-direction schedules for the env's ``"angle"`` mode.

A :class:`Schedule` maps four parameters to the direction theta(t) of the force
F = F0 (cos theta i + sin theta j):

    theta(t) = clip(bias + A w(omega t + phase), -pi/2, pi/2),

with the waveform w one of ``"sine"`` (sin), ``"triangle"`` ((2/pi) asin(sin), the same zero
crossings and extrema as sin, linear in between) and ``"square"`` (the sign of sin, +1 at 0).
The family contains

* the constant push F = F0 i: A = 0, bias = 0 (:meth:`Schedule.constant_push`);
* the paper's sinusoid F = |F0 cos wt| i + F0 sin wt j (Eq. 3): its direction
  atan2(sin wt, |cos wt|) is exactly the triangle wave of swing pi/2,
  (pi/2) (2/pi) asin(sin wt) (:meth:`Schedule.paper_sinusoid`).

In the env the angle is held for one control interval, so a schedule is sampled at the middle of
each interval (:meth:`Schedule.action_at_step`): the piecewise-constant approximation of the
continuous forcing, good while omega x control interval is well below pi (at the default 2 ms,
omega <= 500 rad/s gives >= 6 intervals per period).

:func:`schedule_from_vector` maps a point of the unit box to a schedule (log-scale omega), the
parameterisation a black-box optimiser or a schedule-parameter action works in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

WAVEFORMS = ("sine", "triangle", "square")
HALF_PI = 0.5 * math.pi


def waveform_value(waveform: str, phi: float | np.ndarray) -> float | np.ndarray:
    """w(phi) in [-1, 1] for a waveform of :data:`WAVEFORMS` (period 2 pi, w(0) = 0 but square)."""
    s = np.sin(phi)
    if waveform == "sine":
        out = s
    elif waveform == "triangle":
        out = (2.0 / math.pi) * np.arcsin(np.clip(s, -1.0, 1.0))
    elif waveform == "square":
        out = np.where(s >= 0.0, 1.0, -1.0)
    else:
        raise ValueError(f"waveform = {waveform!r}: must be one of {WAVEFORMS}")
    return float(out) if np.ndim(out) == 0 else out


def _check(name: str, value: Any, lo: float, hi: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a number in [{lo:g}, {hi:g}]") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{name} = {value!r}: must be a finite number in [{lo:g}, {hi:g}]")
    return v


@dataclass(frozen=True)
class Schedule:
    """theta(t) = clip(bias + amplitude w(omega t + phase), -pi/2, pi/2); angles in rad."""

    omega: float = 0.0
    amplitude: float = 0.0
    bias: float = 0.0
    waveform: str = "sine"
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", _check("omega", self.omega, 0.0, 1e6))
        object.__setattr__(self, "amplitude", _check("amplitude", self.amplitude, 0.0, HALF_PI))
        object.__setattr__(self, "bias", _check("bias", self.bias, -HALF_PI, HALF_PI))
        object.__setattr__(self, "phase", _check("phase", self.phase, -1e6, 1e6))
        if self.waveform not in WAVEFORMS:
            raise ValueError(f"waveform = {self.waveform!r}: must be one of {WAVEFORMS}")

    # -------------------------------------------------------------- members of the family
    @classmethod
    def constant_push(cls, angle: float = 0.0) -> Schedule:
        """The constant force F0 (cos angle i + sin angle j); angle 0: the push along +x."""
        return cls(omega=0.0, amplitude=0.0, bias=angle)

    @classmethod
    def paper_sinusoid(cls, omega: float) -> Schedule:
        """The paper's F = |F0 cos wt| i + F0 sin wt j: a triangle of swing pi/2 in angle."""
        return cls(omega=omega, amplitude=HALF_PI, bias=0.0, waveform="triangle")

    # -------------------------------------------------------------- evaluation
    def angle(self, t: float | np.ndarray) -> float | np.ndarray:
        """Force direction theta(t), rad, in [-pi/2, pi/2]."""
        w = waveform_value(self.waveform, self.omega * np.asarray(t, dtype=np.float64) + self.phase)
        out = np.clip(self.bias + self.amplitude * np.asarray(w), -HALF_PI, HALF_PI)
        return float(out) if np.ndim(out) == 0 else out

    def action_at_step(self, k: int | np.ndarray, control_interval: float) -> float | np.ndarray:
        """The ``"angle"``-mode action (theta / (pi/2), in [-1, 1]) for control interval k (from
        0), the angle at the interval's midpoint."""
        t = (np.asarray(k, dtype=np.float64) + 0.5) * control_interval
        out = np.asarray(self.angle(t)) / HALF_PI
        return float(out) if np.ndim(out) == 0 else out

    def period(self) -> float:
        """2 pi / omega, s (inf for a constant schedule)."""
        if self.omega == 0.0 or self.amplitude == 0.0:
            return math.inf
        return 2.0 * math.pi / self.omega

    def label(self) -> str:
        """A short name: ``push``, ``sinusoid_w100`` or e.g. ``triangle_w300_A30_b0``."""
        if self.amplitude == 0.0 or self.omega == 0.0:
            return "push" if self.bias == 0.0 else f"constant_b{math.degrees(self.bias):.3g}"
        if self.waveform == "triangle" and self.amplitude == HALF_PI and self.bias == 0.0:
            return f"sinusoid_w{self.omega:.4g}"
        return (
            f"{self.waveform}_w{self.omega:.4g}_A{math.degrees(self.amplitude):.3g}"
            f"_b{math.degrees(self.bias):.3g}"
        )

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Schedule:
        keys = ("omega", "amplitude", "bias", "waveform", "phase")
        return cls(**{k: d[k] for k in keys if k in d})


#: The box a search explores: omega (rad/s, log scale), swing A and bias (rad).
SEARCH_BOUNDS = {
    "omega": (40.0, 500.0),
    "amplitude": (0.0, HALF_PI),
    "bias": (-math.pi / 6.0, math.pi / 6.0),
}


def omega_of_action(a: float, omega_min: float, omega_max: float) -> float:
    """The ``"frequency"``-mode omega of an action a in [-1, 1]: log-linear from omega_min
    (a = -1) to omega_max (a = 1). The one home of the frequency mode's log map (its inverse,
    :func:`action_of_omega`, is what the observation shows and what a constant omega is)."""
    return omega_min * (omega_max / omega_min) ** (0.5 * (a + 1.0))


def action_of_omega(omega: float, omega_min: float, omega_max: float) -> float:
    """The action in [-1, 1] of ``omega`` under :func:`omega_of_action` (omega in the range)."""
    return 2.0 * math.log(omega / omega_min) / math.log(omega_max / omega_min) - 1.0


def schedule_from_vector(
    u: Sequence[float], waveform: str, bounds: Mapping[str, tuple[float, float]] = SEARCH_BOUNDS
) -> Schedule:
    """The schedule at u in [0, 1]^3 (omega log-linear, A and bias linear; u clipped to [0, 1])."""
    if len(u) != 3:
        raise ValueError(f"u: expected 3 numbers (omega, amplitude, bias), got {len(u)}")
    u = [min(max(float(v), 0.0), 1.0) for v in u]
    lo, hi = bounds["omega"]
    omega = math.exp(math.log(lo) + u[0] * (math.log(hi) - math.log(lo)))
    a_lo, a_hi = bounds["amplitude"]
    b_lo, b_hi = bounds["bias"]
    return Schedule(omega=omega, amplitude=a_lo + u[1] * (a_hi - a_lo),
                    bias=b_lo + u[2] * (b_hi - b_lo), waveform=waveform)  # fmt: skip


def vector_from_schedule(
    schedule: Schedule, bounds: Mapping[str, tuple[float, float]] = SEARCH_BOUNDS
) -> np.ndarray:
    """The point u of [0, 1]^3 that :func:`schedule_from_vector` maps to ``schedule`` (clipped
    to the box when a parameter lies outside it)."""
    lo, hi = bounds["omega"]
    omega = min(max(schedule.omega, lo), hi)
    a_lo, a_hi = bounds["amplitude"]
    b_lo, b_hi = bounds["bias"]
    u = np.array([
        (math.log(omega) - math.log(lo)) / (math.log(hi) - math.log(lo)),
        (schedule.amplitude - a_lo) / (a_hi - a_lo),
        (schedule.bias - b_lo) / (b_hi - b_lo),
    ])  # fmt: skip
    return np.clip(u, 0.0, 1.0)


__all__ = ["HALF_PI", "SEARCH_BOUNDS", "WAVEFORMS", "Schedule", "action_of_omega",
           "omega_of_action", "schedule_from_vector", "vector_from_schedule",
           "waveform_value"]  # fmt: skip
