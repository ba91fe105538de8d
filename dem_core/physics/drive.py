"""The drive on the intruder (docs/model.md §5, the paper's Eq. 3): an oscillating force

    F(t) = |F0 cos theta| i + F0 sin theta j,     theta = phase_ref + omega (step - step_ref) dt

(its x component never pulls back). The drive's state is one float64 array, ``State.drive``, whose
slots are named here and nowhere else; the phase is integrated from the step at which the drive was
last set, so changing omega continues from the current phase and the force never jumps.
"""

from __future__ import annotations

import math

import numpy as np

from ..support.jit import njit

# Slots of ``State.drive``.
DRIVE_F0 = 0  # amplitude F0, N
DRIVE_OMEGA = 1  # angular frequency omega, rad/s
DRIVE_PHASE_REF = 2  # phase theta at step DRIVE_STEP_REF, rad
DRIVE_STEP_REF = 3  # the step the phase is counted from (stored as a float64)
DRIVE_SIZE = 4


def drive_off() -> np.ndarray:
    """The state of a drive that is off (F0 = 0)."""
    return np.zeros(DRIVE_SIZE)


@njit
def drive_phase(drive: np.ndarray, step: int, dt: float) -> float:
    """The phase theta at integer step ``step`` (time step * dt)."""
    step_ref = np.int64(drive[DRIVE_STEP_REF])
    return drive[DRIVE_PHASE_REF] + drive[DRIVE_OMEGA] * ((step - step_ref) * dt)


@njit
def drive_force(drive: np.ndarray, step: int, dt: float):
    """The drive force ``(F_x, F_y)`` at step ``step``: (|F0 cos theta|, F0 sin theta)."""
    F0 = drive[DRIVE_F0]
    theta = drive_phase(drive, step, dt)
    return abs(F0 * math.cos(theta)), F0 * math.sin(theta)


__all__ = [
    "DRIVE_F0",
    "DRIVE_OMEGA",
    "DRIVE_PHASE_REF",
    "DRIVE_SIZE",
    "DRIVE_STEP_REF",
    "drive_force",
    "drive_off",
    "drive_phase",
]
