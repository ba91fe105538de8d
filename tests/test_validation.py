"""One numeric check (dem_core.support.validation) behind config files, env keywords and CLI
options."""

from __future__ import annotations

import argparse
import math

import pytest

from agents.common.cli_args import number
from dem_core.configuration.config import ConfigError, load_config
from dem_core.support.validation import parse_number, requirement
from undulate_env.task import TaskSpec


@pytest.mark.parametrize(
    ("value", "kwargs", "expected"),
    [
        (1.5, {}, 1.5),
        ("2.5", {"lo": 0.0}, 2.5),
        (3, {"lo": 0.0, "hi": 3.0}, 3.0),
        (0.0, {"lo": 0.0}, 0.0),
    ],
)
def test_accepts_numbers_in_range(value, kwargs, expected):
    assert parse_number(value, **kwargs) == (expected, None)


@pytest.mark.parametrize(
    ("value", "kwargs", "problem"),
    [
        (0.0, {"lo": 0.0, "lo_open": True}, "must be > 0"),
        (3.0, {"lo": 0.0, "hi": 3.0, "hi_open": True}, "must be in [0, 3)"),
        (-1, {"hi": -2.0}, "must be <= -2"),
        (math.nan, {}, "must be finite"),
        (math.inf, {"lo": 0.0}, "must be finite; must be >= 0"),
        ("abc", {"lo": 1.0}, "expected a number (float); must be >= 1"),
        (True, {}, "expected a number (float); must be a finite number"),
        (None, {}, "expected a number (float); must be a finite number"),
    ],
)
def test_rejects_with_the_range_in_words(value, kwargs, problem):
    assert parse_number(value, **kwargs) == (None, problem)


def test_every_layer_words_the_range_the_same():
    need = requirement(0.0, lo_open=True)
    with pytest.raises(ValueError, match=f"^F0: got -1.0; {need}$"):
        TaskSpec(F0=-1.0)
    with pytest.raises(argparse.ArgumentTypeError, match=f"got '-1'; {need}"):
        number(0.0, lo_open=True)("-1")
    with pytest.raises(ConfigError, match=f"time_step: got -1.0; {need}"):
        load_config("small", {"time_step": -1.0})
