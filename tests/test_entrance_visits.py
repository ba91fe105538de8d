"""The visits rule of ``benchmarks/entrance_hops.py`` (its docstring), on a made-up call tree."""

from __future__ import annotations

from benchmarks.entrance_hops import Visits


def feed(visits: Visits, events: list[tuple[str, str, str]]) -> dict:
    for event, module, qual in events:
        name = qual.rsplit(".", 1)[-1]
        visits.event(event, module, qual, name, "<string>" if name == "__init__" else "x.py")
    return visits.summary()


def test_each_function_is_followed_once_and_a_stop_is_a_change_of_module() -> None:
    run, cache = "agents.sweeps.run", "dem_core.preparation.cache"
    cfg = "dem_core.configuration.config"
    events = [
        ("call", "benchmarks", "outside"),  # before the root: not seen
        ("call", run, "execute"),
        ("call", cache, "load"), ("call", cfg, "check"), ("return", cfg, "check"),
        ("return", cache, "load"),
        ("call", cache, "load"), ("call", "dem_core.support.x", "deep"),  # a repeat: not followed
        ("return", "dem_core.support.x", "deep"), ("return", cache, "load"),
        ("call", run, "helper"), ("return", run, "helper"),  # back up: a climb, a revisit
        ("call", run, "helper.<locals>.<lambda>"), ("call", cfg, "other"),  # not read, nor below
        ("return", cfg, "other"), ("return", run, "helper.<locals>.<lambda>"),
        ("call", cfg, "Config.__init__"), ("return", cfg, "Config.__init__"),  # generated
        ("call", cfg, "check"), ("return", cfg, "check"),  # a repeat
        ("return", run, "execute"),
        ("call", cfg, "after"), ("return", cfg, "after"),  # after the root returned
    ]  # fmt: skip
    s = feed(Visits(("agents.sweeps.run", "execute")), events)
    assert s["sequence"] == [f"{run}.execute", f"{cache}.load", f"{cfg}.check", f"{run}.helper"]
    assert (s["stops"], s["modules"], s["revisits"], s["climbs"]) == (4, 3, 1, 1)


def test_the_depth_bound() -> None:
    mods = [f"dem_core.m{k}" for k in range(5)]
    calls = [("call", m, f"f{k}") for k, m in enumerate(mods)]
    returns = [("return", m, f"f{k}") for k, m in reversed(list(enumerate(mods)))]
    assert feed(Visits(None, depth=2), calls + returns)["stops"] == 3
    assert feed(Visits(None, depth=6), calls + returns)["stops"] == 5
