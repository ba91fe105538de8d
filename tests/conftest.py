"""Shared fixtures: fast packing protocols, a session packing factory, an isolated packing cache.

Packings: the default :class:`~dem_core.preparation.packing.PackingProtocol` is tuned for quality
(minutes on the paper system); tests use one of two shortened protocols, by what they need:

* ``quick`` (20 growth stages x 200 steps, 2000 relaxation steps): a dense, valid small-preset
  packing in a few seconds, for I/O, the cache, sweeps and the CLI, which need *a* packing;
* ``settled`` (30 x 300, 5000): a longer relaxation, for physics tests that need a contact-rich
  packing close to rest (energy balance, neighbour lists, strips).

:func:`make_packing` builds each (phi, seed, protocol) once per session and hands out independent
copies (:meth:`dem_core.Simulation.copy`), so a test may run or edit its packing freely.

The packing cache (``UNDULATE_CACHE_DIR``, :mod:`dem_core.preparation.cache`) points at a session
temporary folder for the whole run, before any fixture or test can touch it: no test writes packings
into the user's ``~/.cache/undulate``. Subprocesses (sweep workers, CLI runs) inherit it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from dem_core.engine.simulation import Simulation
from dem_core.preparation.cache import CACHE_DIR_ENV
from dem_core.preparation.packing import PackingProtocol, prepare_packing

#: Overrides of the default protocol (the form RunSpec and sweep files take).
QUICK_PROTOCOL = {"growth_stages": 20, "steps_per_stage": 200, "relax_steps": 2000}
SETTLED_PROTOCOL = {"growth_stages": 30, "steps_per_stage": 300, "relax_steps": 5_000}
PROTOCOLS = {"quick": QUICK_PROTOCOL, "settled": SETTLED_PROTOCOL}


@pytest.fixture(scope="session", autouse=True)
def isolated_packing_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The packing cache of this test session: a temporary folder, set before anything runs."""
    root = tmp_path_factory.mktemp("packing-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CACHE_DIR_ENV, str(root))
        yield root


@pytest.fixture(scope="session")
def quick_protocol_overrides() -> dict[str, int]:
    """The quick protocol as ``packing_protocol`` overrides (RunSpec, sweep files, the CLI)."""
    return dict(QUICK_PROTOCOL)


@pytest.fixture(scope="session")
def quick_protocol() -> PackingProtocol:
    return PackingProtocol(**QUICK_PROTOCOL)


@pytest.fixture(scope="session")
def settled_protocol() -> PackingProtocol:
    return PackingProtocol(**SETTLED_PROTOCOL)


@pytest.fixture(scope="session")
def make_packing() -> Callable[..., Simulation]:
    """``make_packing(phi, seed, protocol="quick", preset="small")``: a fresh copy of a packing.

    Each distinct packing is prepared once per session; every call returns its own copy.
    """
    built: dict[tuple, Simulation] = {}

    def make(
        packing_fraction: float, seed: int, protocol: str = "quick", preset: str = "small"
    ) -> Simulation:
        key = (preset, packing_fraction, seed, protocol)
        if key not in built:
            built[key] = prepare_packing(
                preset, packing_fraction, seed=seed, protocol=PackingProtocol(**PROTOCOLS[protocol])
            )
        return built[key].copy()

    return make


def pytest_report_header(config: pytest.Config) -> str:
    # Say where packings go, so a stray write to the user's cache would be noticed.
    return f"packing cache: {os.environ.get(CACHE_DIR_ENV, '(session temporary folder)')}"
