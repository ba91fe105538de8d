"""The run settings every entrance shares have one home: dem_core.configuration.run_defaults.

``undulate run``, a sweep file, :class:`RunSpec` and the env's task must agree on a setting they
share; each takes its default and range from the one module, so this test only checks that they
do (a literal written back into one of them would fail here).
"""

from __future__ import annotations

import dataclasses

import pytest

from agents.cli import build_parser
from agents.sweeps.run import RunSpec
from agents.sweeps.sweep import Jam, Sweep, sweep_from_dict
from dem_core import load_config
from dem_core.configuration import run_defaults as D
from undulate_env.task import ARGUMENT_RULES, TaskSpec

SHARED = {
    "time_cap": D.TIME_CAP, "sample_every": D.SAMPLE_EVERY, "contact_every": D.CONTACT_EVERY,
    "control_steps": D.CONTROL_STEPS, "histogram_bins": D.HISTOGRAM_BINS,
    "jam_window": D.JAM_WINDOW, "jam_min_progress": D.JAM_MIN_PROGRESS,
}  # fmt: skip


def _defaults(cls: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls)}


def test_run_spec_and_sweep_take_the_shared_defaults() -> None:
    for cls in (RunSpec, Sweep):
        defaults = _defaults(cls)
        assert {k: defaults[k] for k in SHARED} == SHARED, cls.__name__
    assert (Jam().window, Jam().min_progress) == (D.JAM_WINDOW, D.JAM_MIN_PROGRESS)
    sweep = sweep_from_dict({"preset": "small", "packing_fractions": [0.807], "omegas": [100.0],
                             "F0": [0.8], "time_cap": 0.1})  # fmt: skip
    assert (sweep.jam_window, sweep.jam_min_progress) == (D.JAM_WINDOW, D.JAM_MIN_PROGRESS)


def test_the_run_command_takes_the_shared_defaults() -> None:
    args = build_parser().parse_args(["run", "--phi", "0.807"])
    for key in ("time_cap", "sample_every", "contact_every", "jam_window", "jam_min_progress"):
        assert getattr(args, key) == SHARED[key], key


def test_ranges_are_the_shared_ones() -> None:
    assert ARGUMENT_RULES["packing_fraction"] == D.RUN_RULES["packing_fraction"]
    assert ARGUMENT_RULES["basal_rule"] == D.RUN_RULES["basal_rule"]
    with pytest.raises(ValueError, match="jam_window"):
        RunSpec(packing_fraction=0.807, omega=100.0, F0=0.8, jam_window=0.0)
    with pytest.raises(ValueError, match="jam.window"):
        sweep_from_dict({"preset": "small", "packing_fractions": [0.807], "omegas": [100.0],
                         "F0": [0.8], "time_cap": 0.1, "jam": {"window": 0}})  # fmt: skip


@pytest.mark.parametrize("preset", ["small", "paper"])
def test_the_control_steps_are_the_control_interval_at_the_presets_time_step(preset) -> None:
    dt = load_config(preset).time_step
    assert D.CONTROL_STEPS * dt == pytest.approx(D.CONTROL_INTERVAL, rel=1e-12)
    # the env's default frame_skip is then the run's control step count
    assert TaskSpec(preset=preset, n_packings=1).frame_skip == D.CONTROL_STEPS
