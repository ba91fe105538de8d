"""The settings of a run that every entrance shares, declared once: defaults and ranges.

A run is started from ``undulate run``, a sweep file (:class:`agents.sweeps.sweep.Sweep`), a
:class:`agents.sweeps.run.RunSpec` or, as an episode, the env's task
(:class:`undulate_env.task.TaskSpec`). Where these name the same setting, its default and its
accepted range come from here, so that the entrances cannot drift apart. The ranges are rules of
:func:`dem_core.support.schema.check_arguments` (``lo``, ``hi``, ``lo_open``, ``hi_open``,
``choices``).

The step counts are those of the presets' time step, 3.2 us (``configs/*.yaml``); a run at another
time step keeps the step counts, and so samples and controls at other physical intervals.
"""

from __future__ import annotations

from typing import Any

from ..physics.basal import BASAL_RULES
from ..support.schema import MAX_SEED

#: Physical time cap of a run, s.
TIME_CAP = 0.3
#: Steps between samples of the intruder (0.4 ms).
SAMPLE_EVERY = 125
#: Steps between samples of the near-intruder observables (1.2 ms, the paper's storage interval).
CONTACT_EVERY = 375
#: The control interval, s: a run's policy acts, and an env step lasts, this long by default.
CONTROL_INTERVAL = 2e-3
#: The control interval in steps (625 x 3.2 us = 2 ms).
CONTROL_STEPS = 625
#: Bins of a run's histogram of the intruder's speed.
HISTOGRAM_BINS = 50
#: The stop rule of a run: jammed once less than ``JAM_MIN_PROGRESS`` (m) of new ground was gained
#: in ``JAM_WINDOW`` (s) (:class:`dem_core.measurement.jam.JamDetector`).
JAM_WINDOW = 1.0
JAM_MIN_PROGRESS = 1.0e-4

#: Ranges shared by several settings.
POSITIVE: dict[str, Any] = {"lo": 0.0, "lo_open": True}
NON_NEGATIVE: dict[str, Any] = {"lo": 0.0}
AT_LEAST_ONE: dict[str, Any] = {"lo": 1}
#: A packing fraction: strictly between 0 and 1.
PACKING_FRACTION: dict[str, Any] = {"lo": 0.0, "hi": 1.0, "lo_open": True, "hi_open": True}
BASAL_RULE: dict[str, Any] = {"choices": BASAL_RULES}

#: The range of each setting of a run, by its name in :class:`agents.sweeps.run.RunSpec` (a
#: sweep's axes take the range of their setting: ``packing_fractions`` that of
#: ``packing_fraction``).
RUN_RULES: dict[str, dict[str, Any]] = {
    "packing_fraction": PACKING_FRACTION,
    "omega": NON_NEGATIVE,
    "F0": NON_NEGATIVE,
    "seed": {"lo": 0, "hi": MAX_SEED},
    "time_cap": POSITIVE,
    "sample_every": AT_LEAST_ONE,
    "contact_every": AT_LEAST_ONE,
    "control_steps": AT_LEAST_ONE,
    "jam_window": POSITIVE,
    "jam_min_progress": NON_NEGATIVE,
    "histogram_bins": AT_LEAST_ONE,
    "basal_rule": BASAL_RULE,
    "intruder_basal_rule": BASAL_RULE,
    "packing_basal_rule": BASAL_RULE,
    "packing_time_step": POSITIVE,
}

__all__ = [
    "AT_LEAST_ONE",
    "BASAL_RULE",
    "CONTACT_EVERY",
    "CONTROL_INTERVAL",
    "CONTROL_STEPS",
    "HISTOGRAM_BINS",
    "JAM_MIN_PROGRESS",
    "JAM_WINDOW",
    "NON_NEGATIVE",
    "PACKING_FRACTION",
    "POSITIVE",
    "RUN_RULES",
    "SAMPLE_EVERY",
    "TIME_CAP",
]
