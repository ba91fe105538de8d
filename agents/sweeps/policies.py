"""Baseline forcing policies (docs/model.md §13): the paper's sinusoid, a constant angle, after-jam.

A policy drives a :class:`dem_core.Simulation` through ``set_drive`` only, so the same object works
on the core directly (:mod:`agents.sweeps.run` calls :meth:`Policy.reset` once,
:meth:`Policy.control` every control interval and :meth:`Policy.on_jam` when the run is declared
jammed) and through the Gymnasium env (:meth:`Policy.angle_at` / :meth:`Policy.omega_at` give the
action for the env's ``"angle"`` and ``"frequency"`` modes at a time t since the start of the
episode, :meth:`Policy.env_action` maps them onto the env's action space, and ``policy.act(env,
info)`` returns the next action of an episode from the last ``info``).

The drive is F = |F0 cos theta| i + F0 sin theta j with theta = phase + omega (t - t_set)
(``Simulation.set_drive``). :class:`SinusoidPolicy` sets it once, with phase 0 at the start of the
run, so the force is exactly the paper's Eq. 3, F_h(t) = |F0 cos wt| i + F0 sin wt j.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

SINUSOID = "sinusoid"
CONSTANT = "constant"
AFTER_JAM = "after_jam"
POLICIES = (SINUSOID, CONSTANT, AFTER_JAM)


def drive_angle(theta: float) -> float:
    """Direction (rad, in [-pi/2, pi/2]) of |cos theta| i + sin theta j."""
    return math.atan2(math.sin(theta), abs(math.cos(theta)))


class Policy:
    """Base class: a drive amplitude F0 and a rule for the phase/frequency of the force."""

    name = "policy"

    def __init__(self, F0: float):
        if not (math.isfinite(F0) and F0 >= 0):
            raise ValueError(f"F0 = {F0!r}: must be finite and >= 0")
        self.F0 = float(F0)
        self.t_start = 0.0

    # ---------------------------------------------------------------- on the core
    def reset(self, sim) -> None:
        """Set the drive at the start of a run (time ``sim.time``)."""
        self.t_start = float(sim.time)

    def control(self, sim) -> None:
        """Called every control interval; the baselines change nothing here."""

    def on_jam(self, sim) -> bool:
        """The run was declared jammed. Return True to keep going (the policy reacted)."""
        return False

    @property
    def stop_on_jam(self) -> bool:
        """Whether a jam ends the run now."""
        return True

    def describe(self) -> dict[str, Any]:
        return {"policy": self.name, "F0": self.F0}

    def state(self) -> dict[str, Any]:
        """What the policy remembers during a run (JSON-able), for a run checkpoint; the drive
        itself lives in the simulation's state."""
        return {"t_start": self.t_start}

    def restore(self, state: dict[str, Any]) -> None:
        """Take up a run where :meth:`state` left it (instead of :meth:`reset`, which would set
        the drive afresh)."""
        self.t_start = float(state["t_start"])

    # ---------------------------------------------------------------- through the env
    def phase_at(self, t: float) -> float:
        """Drive phase theta at time t since the start."""
        raise NotImplementedError

    def omega_at(self, t: float) -> float:
        """Oscillation frequency (rad/s) at time t since the start."""
        raise NotImplementedError

    def angle_at(self, t: float) -> float:
        """Force direction (rad, in [-pi/2, pi/2]) at time t since the start."""
        return drive_angle(self.phase_at(t))

    def env_action(self, action_space: Any, action_mode: str, t: float, **scale: float):
        """The env action at time t: an angle in rad or an omega in rad/s, mapped onto a Box.

        For a Box whose bounds are [-1, 1] (a normalised action) the angle is divided by pi/2 and
        omega mapped log-linearly between ``omega_min`` and ``omega_max`` (keyword arguments,
        default 1 and 1000 rad/s); other Boxes get the physical value, clipped to the bounds.
        """
        if action_mode == "angle":
            value, norm = self.angle_at(t), self.angle_at(t) / (0.5 * math.pi)
        elif action_mode == "frequency":
            lo, hi = scale.get("omega_min", 1.0), scale.get("omega_max", 1000.0)
            w = min(max(self.omega_at(t), lo), hi)
            value = w
            norm = 2.0 * (math.log(w) - math.log(lo)) / (math.log(hi) - math.log(lo)) - 1.0
        else:
            raise ValueError(f"action_mode = {action_mode!r}: must be 'angle' or 'frequency'")
        low = np.asarray(getattr(action_space, "low", -1.0), dtype=np.float64)
        high = np.asarray(getattr(action_space, "high", 1.0), dtype=np.float64)
        normalised = np.allclose(low, -1.0) and np.allclose(high, 1.0)
        a = norm if normalised else value
        shape = getattr(action_space, "shape", None) or (1,)
        dtype = getattr(action_space, "dtype", np.float32)
        return np.clip(np.full(shape, a, dtype=np.float64), low, high).astype(dtype)

    def act(self, env: Any, info: Mapping[str, Any]) -> np.ndarray:
        """The action for ``GranularIntruder-v0`` given the last ``info`` (reset's or step's).

        ``info["time"]`` is the time since the episode started. In ``"angle"`` mode the env holds
        the direction for one control interval, so the angle is taken at the interval's midpoint
        (the piecewise-constant approximation of the continuous forcing); in ``"frequency"`` mode
        the env integrates the phase itself and gets omega. An info with ``elapsed_steps == 0``
        starts a new episode; ``info["jammed"]`` is passed to :meth:`on_jam_time`.
        """
        task = env.unwrapped.task
        t = float(info.get("time", 0.0))
        if int(info.get("elapsed_steps", 0)) == 0:
            self.begin_episode()
        if info.get("jammed", False):
            self.on_jam_time(t)
        if task.action_mode == "angle":
            t += 0.5 * task.control_interval
        elif task.action_mode != "frequency":
            raise ValueError(f"{self.name}: action_mode {task.action_mode!r} is not supported")
        return self.env_action(
            env.unwrapped.action_space, task.action_mode, t,
            omega_min=task.omega_min, omega_max=task.omega_max,
        )  # fmt: skip

    def begin_episode(self) -> None:
        """Forget per-episode state (env use)."""
        self.t_start = 0.0

    def on_jam_time(self, t: float) -> None:
        """The env reported a jam at episode time t; the baselines ignore it."""


class SinusoidPolicy(Policy):
    """The paper's forcing F_h(t) = |F0 cos wt| i + F0 sin wt j (Eq. 3), t from the run start."""

    name = SINUSOID

    def __init__(self, omega: float, F0: float):
        super().__init__(F0)
        if not (math.isfinite(omega) and omega >= 0):
            raise ValueError(f"omega = {omega!r}: must be finite and >= 0")
        self.omega = float(omega)

    def reset(self, sim) -> None:
        super().reset(sim)
        sim.set_drive(F0=self.F0, omega=self.omega, phase=0.0)

    def phase_at(self, t: float) -> float:
        return self.omega * t

    def omega_at(self, t: float) -> float:
        return self.omega

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "omega": self.omega}


class ConstantAnglePolicy(Policy):
    """A force of constant direction ``angle`` (rad, in [-pi/2, pi/2]; 0 = +x): omega = 0."""

    name = CONSTANT

    def __init__(self, F0: float, angle: float = 0.0):
        super().__init__(F0)
        if not (abs(angle) <= 0.5 * math.pi):
            raise ValueError(f"angle = {angle!r}: must be in [-pi/2, pi/2]")
        self.angle = float(angle)
        self.omega = 0.0

    def reset(self, sim) -> None:
        super().reset(sim)
        sim.set_drive(F0=self.F0, omega=0.0, phase=self.angle)

    def phase_at(self, t: float) -> float:
        return self.angle

    def omega_at(self, t: float) -> float:
        return 0.0

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "angle": self.angle, "omega": 0.0}


class AfterJamPolicy(Policy):
    """Constant angle until the run is declared jammed, then the sinusoid (paper's "after jam").

    At the switch the drive becomes |F0 cos w(t - t_s)| i + F0 sin w(t - t_s) j: Eq. 3 restarted at
    the switch time t_s, continuous with the constant force along +x (angle 0). A second jam ends
    the run.
    """

    name = AFTER_JAM

    def __init__(self, omega: float, F0: float, angle: float = 0.0):
        super().__init__(F0)
        self._constant = ConstantAnglePolicy(F0, angle)
        self._sinusoid = SinusoidPolicy(omega, F0)
        self.omega = float(omega)
        self.angle = float(angle)
        self.switch_time: float | None = None

    def reset(self, sim) -> None:
        super().reset(sim)
        self.switch_time = None
        self._constant.reset(sim)

    def switch(self, sim) -> None:
        """Start the sinusoid now (phase = the constant angle, so the force does not jump)."""
        self.switch_time = float(sim.time) - self.t_start
        sim.set_drive(F0=self.F0, omega=self.omega, phase=self.angle)

    def on_jam(self, sim) -> bool:
        if self.switch_time is None:
            self.switch(sim)
            return True
        return False

    def state(self) -> dict[str, Any]:
        return {**super().state(), "switch_time": self.switch_time}

    def restore(self, state: dict[str, Any]) -> None:
        super().restore(state)
        t = state.get("switch_time")
        self.switch_time = None if t is None else float(t)

    def begin_episode(self) -> None:
        super().begin_episode()
        self.switch_time = None

    def on_jam_time(self, t: float) -> None:
        if self.switch_time is None:
            self.switch_time = float(t)

    @property
    def stop_on_jam(self) -> bool:
        return self.switch_time is not None

    def phase_at(self, t: float) -> float:
        if self.switch_time is None or t < self.switch_time:
            return self.angle
        return self.angle + self.omega * (t - self.switch_time)

    def omega_at(self, t: float) -> float:
        return 0.0 if self.switch_time is None or t < self.switch_time else self.omega

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "omega": self.omega,
            "angle": self.angle,
            "switch_time": self.switch_time,
        }


def make_policy(name: str, omega: float, F0: float, angle: float = 0.0) -> Policy:
    """A policy by name: ``sinusoid`` (omega, F0), ``constant`` (F0, angle), ``after_jam``."""
    if name == SINUSOID:
        return SinusoidPolicy(omega, F0)
    if name == CONSTANT:
        return ConstantAnglePolicy(F0, angle)
    if name == AFTER_JAM:
        return AfterJamPolicy(omega, F0, angle)
    raise ValueError(f"policy = {name!r}: must be one of {', '.join(POLICIES)}")


__all__ = [
    "AFTER_JAM",
    "CONSTANT",
    "POLICIES",
    "SINUSOID",
    "AfterJamPolicy",
    "ConstantAnglePolicy",
    "Policy",
    "SinusoidPolicy",
    "drive_angle",
    "make_policy",
]
