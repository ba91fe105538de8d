"""Validation types are built once: a call that checks its arguments (``Simulation.run``,
``strips``, ``set_external_force``, the envs' ``reset`` and ``step``) finds its pydantic adapter in
the cache instead of building a new type and adapter, so long runs neither slow down nor grow in
memory."""

from __future__ import annotations

import dataclasses
import typing

import pytest
from pydantic.fields import FieldInfo

from benchmarks.validation_memory import adapters, env_steps, simulation_runs
from dem_core.configuration.config import BASAL_RULES
from dem_core.physics.basal import check_basal_rule
from dem_core.support.schema import Choice, Integer, List, Name, Number, json_schema
from tests.test_benchmark_inputs import tiny_sim
from undulate_env.vector import GranularIntruderVectorEnv


def test_factories_return_the_same_type_for_the_same_arguments() -> None:
    assert Integer(1, 7) is Integer(1, 7)
    assert Number(0.0, optional=True) is Number(0.0, optional=True)
    assert Choice(BASAL_RULES) is Choice(list(BASAL_RULES))
    assert List(Integer(0, optional=True)) is List(Integer(0, optional=True))
    assert Integer(1, 7) is not Integer(1, 8)
    assert Number(0) is not Number(0.0)  # typed: each keeps its own words in messages
    check_basal_rule("coulomb")
    before = adapters()
    for rule in BASAL_RULES * 50:
        check_basal_rule(rule)
    assert adapters() == before


def test_simulation_calls_build_no_types() -> None:
    # 1,000 runs, strip counts and force settings on a small system (the benchmark's loop)
    assert simulation_runs(1000)["adapters_added"] == 0


def test_env_steps_and_resets_keep_the_cache_and_memory_flat(tmp_path) -> None:
    # 5,000 steps after 500 warm ones (first-call allocations are not growth), a reset every 500
    out = env_steps(str(tmp_path), 5000)
    assert out["adapters_added"] == 0
    if out["rss_growth_mb"] is not None:  # 5000 per-step adapters took about 45 MB
        assert out["rss_growth_mb"] < 8.0

    vec = GranularIntruderVectorEnv(num_envs=2, n_packings=1, frame_skip=1, cache_dir=str(tmp_path))
    vec.reset(seed=0)
    vec.reset(seed=[1, None])
    before = adapters()
    for i in range(20):
        vec.reset(seed=i)
        vec.reset(seed=[i, None])
    assert adapters() == before
    vec.close()


@pytest.mark.parametrize("bad", [0, 21, 2.5])
def test_memoised_types_still_name_the_range(bad) -> None:
    sim = tiny_sim()
    with pytest.raises(ValueError, match=r"strips: got .*; must be an integer in \[1, 20\]"):
        sim.strips = bad


def _metadata(tp: object) -> list[object]:
    """Every ``Annotated`` metadata item under ``tp`` (through unions and nesting)."""
    found = []
    if typing.get_origin(tp) is typing.Annotated:
        found += list(tp.__metadata__)
    for arg in typing.get_args(tp):
        found += _metadata(arg)
    return found


def test_shared_types_hold_no_field_info() -> None:
    """pydantic < 2.7 writes a field's default into a ``FieldInfo`` found in its type's metadata,
    so a memoised type holding one turns a required field into an optional one in the JSON
    Schema once any field of that type has a default."""
    for tp in (Number(0.0, lo_open=True), Number(0.0, 1.0, optional=True), Integer(1, 7),
               Name, List(Number(0.0))):  # fmt: skip
        assert not [m for m in _metadata(tp) if isinstance(m, FieldInfo)], tp


@dataclasses.dataclass(frozen=True)
class _Defaulted:
    skin: Number(0.0, lo_open=True) = 5.0e-4  # type: ignore[valid-type]


@dataclasses.dataclass(frozen=True)
class _Required:
    dt: Number(0.0, lo_open=True)  # type: ignore[valid-type]
    count: Integer(1, 7)  # type: ignore[valid-type]
    tail: Integer(1, 7) = 3  # type: ignore[valid-type]


def test_a_type_shared_with_a_defaulted_field_stays_required_in_the_json_schema() -> None:
    json_schema(_Defaulted)  # the defaulted field's schema first, as a module import would
    schema = json_schema(_Required)
    assert schema["required"] == ["dt", "count"]
    assert schema["properties"]["dt"]["exclusiveMinimum"] == 0.0
    assert "default" not in schema["properties"]["dt"]
    assert schema["properties"]["tail"]["default"] == 3
    count, tail = (schema["properties"][k] for k in ("count", "tail"))
    assert count | {"default": 3, "title": "Tail"} == tail
