"""A scenario: a preset and its overrides resolved once into everything a run starts from.

An entrance (``undulate run``, a sweep's run, the env's task) names a preset, its overrides, a
packing fraction, a packing seed and the basal rules and time steps of the run and of its
packing. :class:`Scenario` holds them resolved and checked, once: the run's validated
:class:`~dem_core.configuration.config.SimulationConfig`, the configuration the packing is
prepared (and cached) under, the packing fraction as a key of the table with its grain counts,
the seed and preparation protocol, and what follows from them (the packing's cache key and file,
whether the domain is the paper's). The layers below take the scenario instead of loading and
validating the preset again.

The scenario is built by :func:`dem_core.preparation.cache.resolve_scenario`, which adds the
packing's cache key and file (the preparation's to compute); :func:`run_configs` is its
configuration half.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ..physics.basal import BASAL_RULE_INDEX
from ..support.errors import ConfigError
from ..support.schema import validate
from .config import BoxConfig, SimulationConfig, load_config, match_packing_fraction, preset_path
from .timestep import check_time_step

if TYPE_CHECKING:  # the protocol is the preparation's type: only named here
    from ..preparation.packing import PackingProtocol

#: A preset given by name or path, as a mapping, or already loaded.
PresetSource = str | os.PathLike[str] | Mapping[str, Any] | SimulationConfig


@dataclass(frozen=True)
class Scenario:
    """A run's starting point, resolved once (see the module docstring); constant."""

    preset: str  # the name or path it came from ("<mapping>", "<config>" otherwise)
    config: SimulationConfig  # the run's: preset, overrides, its basal rules and time step
    packing_config: SimulationConfig  # the preparation's: its rule and time step
    packing_fraction: float  # the key of ``config.packings``
    seed: int
    protocol: PackingProtocol
    packing_key: str  # the packing cache's key (dem_core.preparation.cache)
    cache_path: Path  # the packing's file in the cache

    @functools.cached_property
    def reduced_domain(self) -> bool:
        """Not the paper's box, intruder and Table III counts (computed on first use)."""
        return _differs_from_paper(self.config, self.packing_fraction)  # a key: matched already

    @property
    def counts(self) -> dict[str, int]:
        """The grain counts of the packing fraction, by species."""
        return dict(self.config.packings[self.packing_fraction].counts)

    @property
    def time_step(self) -> float:
        """The run's time step, s."""
        return float(self.config.time_step)

    @property
    def basal_rule(self) -> str:
        """The grains' basal rule (every body's, without an intruder rule)."""
        return self.config.basal_friction.rule

    @property
    def basal_rule_index(self) -> int:
        """The kernel's integer for :attr:`basal_rule`."""
        return BASAL_RULE_INDEX[self.basal_rule]

    @property
    def intruder_basal_rule(self) -> str | None:
        """The intruder's own rule (None: :attr:`basal_rule`)."""
        return self.config.basal_friction.intruder_rule

    @property
    def packing_basal_rule(self) -> str:
        return self.packing_config.basal_friction.rule

    @property
    def rule_indices(self) -> dict[str, int]:
        """The kernel's index of each basal rule name the scenario holds (the run's rules and its
        packing's, checked where they entered: by the entrance, or with the preset). A System
        read from the scenario's packing whose names are these takes their indices instead of
        matching them again (``checked_rules`` of
        :class:`~dem_core.configuration.system.System`)."""
        names = (self.config.basal_friction.rule, self.config.basal_friction.intruder_rule,
                 self.packing_config.basal_friction.rule,
                 self.packing_config.basal_friction.intruder_rule)  # fmt: skip
        return {name: BASAL_RULE_INDEX[name] for name in names if name is not None}

    @property
    def packing_time_step(self) -> float:
        return float(self.packing_config.time_step)


def source_name(source: PresetSource) -> str:
    """How a scenario names the preset it came from."""
    if isinstance(source, SimulationConfig):
        return "<config>"
    if isinstance(source, Mapping):
        return "<mapping>"
    return os.fspath(source)


def run_configs(
    preset: PresetSource,
    overrides: Mapping[str, Any] | None = None,
    *,
    rules: Mapping[str, str | None] | None = None,
    packing_basal_rule: str | None = None,
    packing_time_step: float | None = None,
) -> tuple[SimulationConfig, SimulationConfig]:
    """(the run's configuration, the packing's), each loaded and checked once.

    ``rules``: ``basal_friction`` keys (``rule``, ``intruder_rule``) the run sets over the
    preset's, names the entrance has checked (every entrance checks its rule arguments where they
    enter): they are set over the validated configuration as they are, not validated with the
    preset again. The packing is prepared under ``packing_basal_rule`` (one rule for every body)
    and ``packing_time_step`` where given, else under the run's; its time step is checked against
    the contacts like the run's (named ``packing_time_step``).
    """
    rules = dict(rules or {})
    if isinstance(preset, SimulationConfig):
        if overrides:
            raise ValueError("config_overrides: only with a preset name, path or mapping")
        cfg = preset
    else:
        merged = copy.deepcopy(dict(overrides or {}))
        basal_overrides = merged.get("basal_friction")
        if rules and isinstance(basal_overrides, Mapping):
            # the keys the rules set are the rules' (they win over the overrides): not the
            # overrides' to validate
            merged["basal_friction"] = {k: v for k, v in basal_overrides.items() if k not in rules}
        cfg = load_config(preset, merged)
    if rules:
        cfg = dataclasses.replace(cfg, basal_friction=dataclasses.replace(cfg.basal_friction,
                                                                          **rules))  # fmt: skip
    packing = cfg
    if packing_basal_rule is not None:
        basal = dataclasses.replace(cfg.basal_friction, rule=packing_basal_rule,
                                    intruder_rule=None)  # fmt: skip
        packing = dataclasses.replace(packing, basal_friction=basal)
    if packing_time_step is not None:
        packing = dataclasses.replace(packing, time_step=packing_time_step)
        # the same one check as the run's time_step (a number > 0, then the contacts)
        dt = check_time_step(packing, "packing_time_step")
        packing = dataclasses.replace(packing, time_step=dt)
    return cfg, packing


@functools.cache
def _paper() -> SimulationConfig:
    """The paper's preset, the reference a domain is compared with: loaded once per process."""
    return load_config("paper")


@functools.cache
def _paper_box() -> tuple[float, float]:
    """The paper preset's box (length_x, length_y), validated as :func:`load_config` validates
    it, without loading the rest of the preset."""
    raw = yaml.safe_load(preset_path("paper").read_text(encoding="utf-8"))
    box = validate(BoxConfig, raw["box"], ConfigError, "box")
    return box.length_x, box.length_y


def is_reduced_domain(cfg: SimulationConfig, packing_fraction: float) -> bool:
    """True unless box, intruder start/target and grain counts are the paper's (Table III)."""
    ours = match_packing_fraction(cfg.packings, packing_fraction, missing=None)
    return ours is None or _differs_from_paper(cfg, ours)


def _differs_from_paper(cfg: SimulationConfig, key: float) -> bool:
    """:func:`is_reduced_domain` of ``key``, a key of ``cfg.packings``."""
    # Most presets differ from the paper's box already: the paper's preset is then not loaded
    # (a whole validation) but for its box alone.
    if (cfg.box.length_x, cfg.box.length_y) != _paper_box():
        return True
    paper = _paper()
    ci, pi = cfg.intruder, paper.intruder
    if (ci.start, ci.target_x) != (pi.start, pi.target_x):
        return True
    theirs = match_packing_fraction(paper.packings, key, missing=None)
    return theirs is None or dict(cfg.packings[key].counts) != dict(paper.packings[theirs].counts)


__all__ = ["PresetSource", "Scenario", "is_reduced_domain", "run_configs", "source_name"]
