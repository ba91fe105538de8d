"""How far a setting travels from an entrance to the kernel: a call-by-call trace, counted.

    python benchmarks/entrance_hops.py            # a table
    python benchmarks/entrance_hops.py --json     # the same counts as JSON

Three entrances are traced, each on the small preset with its caches warm (a first, untraced
process builds the packings, the warm start and the compiled kernel, so that the trace follows
the entrance and not a one-off preparation):

* ``execute``: :func:`agents.sweeps.run.execute` of a run capped at 0.1 ms (31 steps);
* ``cli run``: ``undulate run`` with the same run (``agents.cli.main``);
* ``gym.make``: ``gym.make("GranularIntruder-v1", ...)``, ``reset(seed=0)`` and one step.

Each run sets ``basal_rule``, ``packing_fraction`` and ``time_step`` explicitly (the CLI and the
run take the time step from the preset). The trace (:func:`sys.setprofile`) sees every Python call
of a project function (``dem_core``, ``undulate_env``, ``agents``; compiled kernels and other
libraries are not project frames, a project function they call back is). Counted:

* **stops**: calls that enter another project module than the calling project frame's; **module
  changes**: stops plus the returns that go back to another module (the executing module changes);
* **revisits**: stops into a module the trace had already been in and left;
* **climbs**: stops whose callee sits in a higher layer than its caller (a lower part calling
  back up), the layers being the floors and parts of ``tests/test_layering.py``: ``dem_core``'s
  parts in ``dem_core.LAYERS`` order (support lowest), then ``undulate_env``, then ``agents``'
  parts in ``agents.PARTS`` order, then the ``undulate`` command;
* **stops before the kernel**: the stops made before the first call of the kernel's step loop
  (``dem_core.engine.kernel.run_steps``): the path from the entrance down to the first step,
  without the sampling, the metrics and the file writer that follow it;
* **stops by phase**: the stops grouped by the first two project functions on the stack (the
  entrance and the step of it they are made in, ``execute/_prepare``);
* per setting, **hand-offs** (calls that receive its value as an argument, directly or inside a
  mapping or sequence), the **hops** among them (hand-offs into another module than the
  caller's), the **modules** that receive it, and its **checks**: the calls of the functions that
  validate or match it (:data:`CHECKERS`, and the schema's generic checks handed its value),
  attributed as follows so that each counts a check of *that setting*:

  - a checker counts only when it is handed the setting's value (directly or in a mapping or
    sequence) or a whole configuration or System, which holds it: the preset's validation
    matching the preset's own default packing fraction against its table is handed that
    default, not the run's fraction, and checks no setting of the entrance;
  - a checker called inside another checker of the same setting is part of that check (a
    resolution that calls the matcher or the name check it words its error with is one check);
  - inside a preset's validation (``load_config``), a generic check counts only for a setting
    the entrance handed to it in the overrides, or one the entrance takes from the preset
    (:data:`FROM_PRESET`): otherwise what the validation checks is the preset's own value (a key
    of its packings table, its own time step), equal to the setting's by coincidence only;
* **preset loads** (``load_config``) and **validations** of a configuration;
* **evals**: module-level code run (an import, or pydantic evaluating an annotation string in a
  module's namespace when it builds a validation type): not calls, so not stops.

A second count, the **visits** rule (``--rule visits`` prints it; the JSON always holds it under
``visits``), follows the entrance the way one reads it call by call, each function once
(:class:`Visits`). It is the rule that reproduces a code review's count of ``execute`` at
e026b55 (24 modules, 63 stops, 8 climbs, 39 returns to a module already left):

* the entrance is its own call only: for ``execute`` the call of
  :func:`agents.sweeps.run.execute` (the RunSpec is built before it, untraced); for ``cli run``
  ``agents.cli.main``; for ``gym.make`` every project call (the env's constructor, ``reset``,
  ``step`` and ``close``, each a root at depth 0);
* a call is **followed** when its caller (the nearest project frame below it) was followed, it is
  the first call of its function (module and qualified name) in the entrance, it is a function of
  the source (not generated code, such as a dataclass's ``__init__``, nor a lambda, comprehension
  or generator expression: :data:`UNREAD`) and it lies at most :data:`VISIT_DEPTH` (6) project
  frames below the entrance's; a call not followed is not followed into either;
* the followed calls, in call order, are the modules visited: each followed call in another
  module than the previous followed call's is a **stop** (the entrance's own call is the first);
  **modules** the distinct modules, **revisits** the stops into a module already visited, and
  **climbs** the stops whose package is higher (``dem_core`` < ``undulate_env`` < ``agents``) than
  the previous followed call's: back up, after the calls below have returned, or a call back;
* ``sequence`` lists each stop (``module.function``), ``stops_by_module`` counts them per module.

The depth bound and the exclusions are what reproduce the issue's four numbers together at
e026b55 (without the bound: 26 modules, 78 stops, 8 climbs, 52 revisits); they make the count a
reading of the code's first path through the entrance, not a census of its calls.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

PROJECT = ("dem_core", "undulate_env", "agents")
#: The values the traced entrances set (distinct from the presets' defaults where they can be).
KNOBS: dict[str, Any] = {"basal_rule": "stop", "packing_fraction": 0.79, "time_step": 3.2e-6}
#: Functions that check (validate, range-check or match against the table) each setting, by
#: qualified name; the schema's generic checks count only when handed the setting's value.
CHECKERS: dict[str, tuple[str, ...]] = {
    "basal_rule": ("check_basal_rule", "basal_rule_index", "Simulation.set_basal_rule"),
    "packing_fraction": ("_find_packing_key", "resolve_packing_fraction", "_packing_key",
                         "is_reduced_domain", "sweep_from_dict", "match_packing_fraction"),
    "time_step": ("check_time_step", "Simulation.set_time_step", "check_system_time_step"),
}  # fmt: skip
GENERIC_CHECKS = ("_choice.<locals>.check", "Number.<locals>.check", "Integer.<locals>.check")
#: Arguments that hold a whole configuration (a checker handed one checks the settings in it).
WHOLE = ("SimulationConfig", "System", "Simulation")
#: Settings an entrance takes from the preset rather than from its own arguments: the preset's
#: validation of them is the setting's check there.
FROM_PRESET: dict[str, frozenset[str]] = {
    "execute": frozenset({"time_step"}), "cli run": frozenset({"time_step"}),
    "gym.make": frozenset(),
}  # fmt: skip
#: The kernel's step loop: the stops before its first call are "stops before the kernel".
KERNEL_STEP = ("dem_core.engine.kernel", "run_steps")
#: A configuration loaded / validated.
LOADS = ("load_config",)
VALIDATIONS = ("_validate",)
RUN_ARGS = {"packing_fraction": KNOBS["packing_fraction"], "omega": 100.0, "F0": 0.8,
            "basal_rule": KNOBS["basal_rule"], "time_cap": 1e-4}  # fmt: skip
QUICK = {"growth_stages": 20, "steps_per_stage": 200, "relax_steps": 2000}
#: The visits rule (see the docstring): how deep it follows, what it does not read, where each
#: entrance begins (None: at every project call), and the packages from lowest to highest.
VISIT_DEPTH = 6
UNREAD = ("<lambda>", "<listcomp>", "<dictcomp>", "<setcomp>", "<genexpr>")
VISIT_ROOTS: dict[str, tuple[str, str] | None] = {
    "execute": ("agents.sweeps.run", "execute"), "cli run": ("agents.cli", "main"),
    "gym.make": None,
}  # fmt: skip


def layer(module: str) -> int:
    """The layer of a project module: higher floors and later parts rank higher."""
    import agents
    import dem_core

    parts = module.split(".")
    if parts[0] == "dem_core":
        names = [p for p, _ in dem_core.LAYERS]
        return names.index(parts[1]) if len(parts) > 1 and parts[1] in names else len(names)
    if parts[0] == "undulate_env":
        return 20
    if len(parts) > 1 and parts[1] in agents.PARTS:
        return 30 + agents.PARTS.index(parts[1])
    return 40  # agents.cli, the command


def _module(frame) -> str | None:
    name = frame.f_globals.get("__name__", "")
    return name if name.split(".")[0] in PROJECT else None


def _holds(value: Any, wanted: Any, depth: int = 0) -> bool:
    """Whether ``value`` is ``wanted`` (same type and value), or holds it in a mapping/sequence."""
    if type(value) is type(wanted) and value == wanted:
        return True
    if depth >= 4:
        return False
    if isinstance(value, Mapping):
        return any(_holds(v, wanted, depth + 1) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_holds(v, wanted, depth + 1) for v in value[:64])
    return False


class Visits:
    """The visits rule's counts of one entrance (see the module docstring)."""

    def __init__(self, root: tuple[str, str] | None = None, depth: int = VISIT_DEPTH) -> None:
        self.root = root
        self.depth = depth
        self.active = root is None
        self.done = False
        self.followed: list[bool] = []  # per project frame on the stack: followed
        self.seen: set[tuple[str, str]] = set()
        self.visited: set[str] = set()
        self.previous: str | None = None
        self.stops = self.revisits = self.climbs = 0
        self.sequence: list[str] = []
        self.by_module: dict[str, int] = {}

    def event(self, event: str, module: str, qual: str, name: str, filename: str) -> None:
        """One call or return of a project function (``<module>`` code excluded)."""
        if self.done:
            return
        if event == "return":
            if self.active and self.followed:
                self.followed.pop()
                if self.root is not None and not self.followed:
                    self.done = True
            return
        if not self.active:
            if (module, name) != self.root:
                return
            self.active = True
        first = (module, qual) not in self.seen
        self.seen.add((module, qual))
        read = filename != "<string>" and name not in UNREAD
        follow = (not self.followed or self.followed[-1]) and first and read
        follow = follow and len(self.followed) <= self.depth
        self.followed.append(follow)
        if not follow or module == self.previous:
            return
        self.stops += 1
        self.sequence.append(f"{module}.{qual}")
        self.by_module[module] = self.by_module.get(module, 0) + 1
        if module in self.visited:
            self.revisits += 1
        if self.previous is not None and _package(module) > _package(self.previous):
            self.climbs += 1
        self.visited.add(module)
        self.previous = module

    def summary(self) -> dict[str, Any]:
        return {
            "stops": self.stops, "modules": len(self.visited), "revisits": self.revisits,
            "climbs": self.climbs, "depth": self.depth,
            "stops_by_module": dict(sorted(self.by_module.items(), key=lambda kv: -kv[1])),
            "sequence": self.sequence,
        }  # fmt: skip


def _package(module: str) -> int:
    return PROJECT.index(module.split(".")[0])


class Trace:
    """The counts of one traced call (see the module docstring)."""

    def __init__(self, knobs: Mapping[str, Any], from_preset: frozenset[str] = frozenset(),
                 visits_root: tuple[str, str] | None = None) -> None:
        self.knobs = dict(knobs)
        self.visits = Visits(visits_root)
        self.from_preset = from_preset
        self.stack: list[str] = []
        #: per frame on the stack: its qualified name, the settings whose checker it is, and for
        #: a preset's validation the settings its overrides hold (None for other frames)
        self.frames: list[tuple[str, frozenset[str], frozenset[str] | None]] = []
        self.before_kernel: int | None = None
        self.by_phase: dict[str, int] = {}
        self.visited: set[str] = set()
        self.stops = self.changes = self.revisits = self.climbs = self.calls = 0
        self.loads = self.validations = self.evals = 0
        self.by_module: dict[str, int] = {}
        self.climb_edges: list[str] = []
        self.knob = {k: {"hand_offs": 0, "hops": 0, "modules": set(), "checks": 0} for k in knobs}

    def __call__(self, frame, event: str, arg: Any) -> None:
        if event not in ("call", "return"):
            return
        module = _module(frame)
        if module is None:
            return
        if frame.f_code.co_name == "<module>":  # an import, or an annotation string evaluated
            if event == "call":
                self.evals += 1
            return
        code = frame.f_code
        qual = getattr(code, "co_qualname", code.co_name)
        self.visits.event(event, module, qual, code.co_name, code.co_filename)
        if event == "return":
            if self.stack:
                self.stack.pop()
                self.frames.pop()
            if self.stack and self.stack[-1] != module:
                self.changes += 1
            return
        caller = self.stack[-1] if self.stack else None
        self.stack.append(module)
        self.calls += 1
        if self.before_kernel is None and (module, code.co_name) == KERNEL_STEP:
            self.before_kernel = self.stops
        if code.co_name in LOADS:
            self.loads += 1
        if code.co_name in VALIDATIONS and module.endswith("configuration.config"):
            self.validations += 1
        if module != caller:
            self.stops += 1
            self.changes += 1
            self.by_module[module] = self.by_module.get(module, 0) + 1
            phase = "/".join([f[0] for f in self.frames[:2]] or [qual])
            self.by_phase[phase] = self.by_phase.get(phase, 0) + 1
            if module in self.visited:
                self.revisits += 1
            if caller is not None and layer(module) > layer(caller):
                self.climbs += 1
                self.climb_edges.append(f"{caller} -> {module}.{qual}")
        self.visited.add(module)
        args = [frame.f_locals[n] for n in code.co_varnames[: code.co_argcount]
                if n in frame.f_locals]  # fmt: skip
        whole = any(type(a).__name__ in WHOLE for a in args)
        checking: set[str] = set()
        for name, wanted in self.knobs.items():
            k = self.knob[name]
            held = any(_holds(a, wanted) for a in args)
            named = qual in CHECKERS[name] or code.co_name in CHECKERS[name]
            generic = held and qual in GENERIC_CHECKS
            if (named and (held or whole)) or generic:
                checking.add(name)
                if self._counts_check(name, generic):
                    k["checks"] += 1
            if held:
                k["hand_offs"] += 1
                k["modules"].add(module)
                if module != caller:
                    k["hops"] += 1
        preset = None
        if code.co_name in LOADS:
            overrides = frame.f_locals.get("overrides")
            preset = frozenset(n for n, w in self.knobs.items() if _holds(overrides, w))
        self.frames.append((qual, frozenset(checking), preset))

    def _counts_check(self, name: str, generic: bool) -> bool:
        """Whether a check of setting ``name`` is one more check of it (see the docstring)."""
        if any(name in checking for _, checking, _ in self.frames):
            return False  # inside a check of the same setting: part of it
        if generic and name not in self.from_preset:
            loads = [held for _, _, held in self.frames if held is not None]
            if loads and name not in loads[-1]:
                return False  # the preset's own value, in its validation
        return True

    def summary(self) -> dict[str, Any]:
        return {
            "stops": self.stops,
            "stops_before_kernel": self.stops if self.before_kernel is None else self.before_kernel,
            "module_changes": self.changes, "modules": len(self.visited),
            "revisits": self.revisits, "climbs": self.climbs, "calls": self.calls,
            "preset_loads": self.loads, "config_validations": self.validations,
            "evals": self.evals, "climb_edges": self.climb_edges,
            "stops_by_module": dict(sorted(self.by_module.items(), key=lambda kv: -kv[1])),
            "stops_by_phase": dict(sorted(self.by_phase.items(), key=lambda kv: -kv[1])),
            "knobs": {n: {**k, "modules": len(k["modules"])} for n, k in self.knob.items()},
            "visits": self.visits.summary(),
        }  # fmt: skip


# ------------------------------------------------------------------------------ the entrances
def _execute(cache: Path, out: Path) -> Callable[[], Any]:
    from agents.sweeps.run import RunSpec, execute

    def call() -> Any:
        spec = RunSpec(**RUN_ARGS, packing_protocol=QUICK, cache_dir=str(cache))
        return execute(spec, out / "run.h5")

    return call


def _cli(cache: Path, out: Path) -> Callable[[], Any]:
    from agents.cli import main

    argv = ["run", "--phi", str(RUN_ARGS["packing_fraction"]), "--omega", "100", "--F0", "0.8",
            "--basal-rule", RUN_ARGS["basal_rule"], "--time-cap", str(RUN_ARGS["time_cap"]),
            "--packing-protocol", json.dumps(QUICK), "--cache-dir", str(cache), "--out",
            str(out / "cli.h5"), "--overwrite", "--no-progress", "--no-checkpoint"]  # fmt: skip
    return lambda: main(argv)


def _gym(cache: Path, out: Path) -> Callable[[], Any]:
    import gymnasium as gym

    import undulate_env  # noqa: F401 (registers the env)

    def call() -> Any:
        env = gym.make("GranularIntruder-v1", basal_rule=KNOBS["basal_rule"],
                       packing_fraction=KNOBS["packing_fraction"], time_step=KNOBS["time_step"],
                       n_packings=1, cache_dir=str(cache))  # fmt: skip
        env.reset(seed=0)
        env.step(env.action_space.sample() * 0.0)
        env.close()

    return call


ENTRANCES: dict[str, Callable[[Path, Path], Callable[[], Any]]] = {
    "execute": _execute, "cli run": _cli, "gym.make": _gym,
}


def trace_one(name: str, cache: Path, out: Path, traced: bool) -> dict[str, Any] | None:
    """Call entrance ``name`` once; with ``traced`` under the profiler, returning its counts."""
    import io
    from contextlib import redirect_stdout

    call = ENTRANCES[name](cache, out)
    if not traced:
        with redirect_stdout(io.StringIO()):
            call()
        return None
    trace = Trace(KNOBS, FROM_PRESET[name], VISIT_ROOTS[name])
    sys.setprofile(trace)
    try:
        with redirect_stdout(io.StringIO()):
            call()
    finally:
        sys.setprofile(None)
    return trace.summary()


def measure(names: list[str]) -> dict[str, Any]:
    """Each entrance in its own processes: one to warm the caches, one traced."""
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "out"
        out.mkdir()
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        for name in names:
            for traced in (False, True):
                cmd = [sys.executable, __file__, "--one", name, "--cache", str(cache),
                       "--out", str(out), *(["--traced"] if traced else [])]  # fmt: skip
                done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
                if done.returncode != 0:
                    raise RuntimeError(f"{name}: {done.stderr[-2000:]}")
            results[name] = json.loads(done.stdout.strip().splitlines()[-1])
    return results


def visits_table(results: Mapping[str, Any]) -> str:
    cols = ("stops", "modules", "revisits", "climbs")
    lines = [f"{'entrance':<10}" + "".join(f"{c:>10}" for c in cols) + "  most stops"]
    for name, r in results.items():
        v = r["visits"]
        top = ", ".join(f"{m} {n}" for m, n in list(v["stops_by_module"].items())[:4])
        lines.append(f"{name:<10}" + "".join(f"{v[c]:>10}" for c in cols) + f"  {top}")
    return "\n".join(lines)


def table(results: Mapping[str, Any]) -> str:
    cols = ("stops", "stops_before_kernel", "module_changes", "modules", "revisits", "climbs",
            "preset_loads", "config_validations")  # fmt: skip
    lines = [f"{'entrance':<10}" + "".join(f"{c:>20}" for c in cols)]
    for name, r in results.items():
        lines.append(f"{name:<10}" + "".join(f"{r[c]:>20}" for c in cols))
    lines.append("")
    lines.append(f"{'entrance':<10}{'setting':<18}{'hand-offs':>10}{'hops':>6}{'modules':>9}"
                 f"{'checks':>8}")  # fmt: skip
    for name, r in results.items():
        for knob, k in r["knobs"].items():
            lines.append(f"{name:<10}{knob:<18}{k['hand_offs']:>10}{k['hops']:>6}"
                         f"{k['modules']:>9}{k['checks']:>8}")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="print the counts as JSON")
    p.add_argument("--rule", choices=("calls", "visits"), default="calls",
                   help="the table's count: every call into another module (calls), or the "
                   "modules visited, each function once (visits; see the docstring)")
    p.add_argument("--entrance", action="append", choices=sorted(ENTRANCES),
                   help="trace only this entrance (repeatable; default all)")
    p.add_argument("--one", choices=sorted(ENTRANCES), help=argparse.SUPPRESS)
    p.add_argument("--cache", help=argparse.SUPPRESS)
    p.add_argument("--out", help=argparse.SUPPRESS)
    p.add_argument("--traced", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:  # a child: one entrance, its counts as the last line
        result = trace_one(args.one, Path(args.cache), Path(args.out), args.traced)
        print(json.dumps(result))
        return 0
    results = measure(args.entrance or list(ENTRANCES))
    shown = visits_table(results) if args.rule == "visits" else table(results)
    print(json.dumps(results, indent=1) if args.json else shown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
