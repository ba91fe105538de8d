"""The declarative input schemas (dem_core.support.schema): a table over every declared key, one bad
value of each kind, for every input; and the hostile-user cases they were written for."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import math
import typing
from pathlib import Path
from typing import Annotated, Any

import pytest
import yaml
from pydantic import BaseModel

from agents.cli import main, schemas
from agents.rl.train import ConfigError as TrainConfigError
from agents.rl.train import Normalize, TrainConfig, load_train_config
from agents.sweeps.run import _RUN_RULES, RunSpec
from agents.sweeps.sweep import SweepError, sweep_file_model, sweep_from_dict
from dem_core.configuration.config import (
    BASAL_RULES,
    CONTACT_KEYS,
    ConfigError,
    ContactCoefficients,
    GrainSpecies,
    MaterialConfig,
    SimulationConfig,
    load_config,
)
from dem_core.preparation.packing import PackingProtocol
from dem_core.support.schema import Kind, arguments_model
from undulate_env.task import ARGUMENT_RULES, TaskSpec

ROOT = Path(__file__).resolve().parent.parent


def kind_of(annotation: Any) -> Kind | None:
    """The :class:`Kind` of a constrained type (or of a pydantic field's metadata list)."""
    metadata = (
        annotation
        if isinstance(annotation, list)
        else (typing.get_args(annotation)[1:] if typing.get_origin(annotation) is Annotated else ())
    )
    return next((m for m in metadata if isinstance(m, Kind)), None)


def bad_values(kind: Kind) -> list[Any]:
    """One bad value of each kind for a declared key: wrong type, out of range, nan/inf, a list
    for a scalar (and None where None is not accepted)."""
    if kind.kind == "number":
        out = ["abc", True, math.nan, math.inf, [1.0]]
        if kind.lo is not None:
            out.append(kind.lo if kind.lo_open else kind.lo - 1.0)
        if kind.hi is not None:
            out.append(kind.hi if kind.hi_open else kind.hi + 1.0)
    elif kind.kind == "integer":
        out = [0.5, True, "3", [1]]
        if kind.lo is not None:
            out.append(int(kind.lo) - 1)
        if kind.hi is not None:
            out.append(int(kind.hi) + 1)
    elif kind.kind == "flag":
        out = ["False", 0, [True]]
    elif kind.kind == "choice":
        out = ["no-such-choice", 3, [kind.choices[0]]]
    elif kind.kind in ("name", "text"):
        out = [3, ["x"]] + ([""] if kind.kind == "name" else [])
    elif kind.kind == "list":
        item = kind_of(kind.item)
        out = ([] if kind.scalar else [1, "x"]) + ([[]] if kind.lo else [])
        out += [[v] for v in bad_values(item)[:2]] if item else []
        out += [{"a": 1}]
    else:
        raise AssertionError(kind)
    if not kind.optional:
        out.append(None)
    return out


def declared(tp: Any, prefix: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Kind]]:
    """(path, Kind) of every constrained key under a model or dataclass, recursively."""
    out: list[tuple[tuple[str, ...], Kind]] = []
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        items = [(n, f.metadata, f.annotation) for n, f in tp.model_fields.items()]
    elif dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp, include_extras=True)
        items = [(f.name, hints[f.name], hints[f.name]) for f in dataclasses.fields(tp) if f.init]
    elif isinstance(tp, type) and hasattr(tp, "__required_keys__"):  # a TypedDict
        items = [(n, h, h) for n, h in typing.get_type_hints(tp, include_extras=True).items()]
    else:
        return out
    for name, meta, annotation in items:
        kind = kind_of(meta)
        if kind is not None:
            out.append(((*prefix, name), kind))
            continue
        sub = typing.get_args(annotation)[0] if typing.get_origin(annotation) else annotation
        out += declared(sub, (*prefix, name))
    return out


def nested(path: tuple[str, ...], value: Any) -> dict[str, Any]:
    out: Any = value
    for key in reversed(path):
        out = {key: out}
    return out


def _check(call, error: type[Exception], path: tuple[str, ...], value: Any, prefix: str = ""):
    with pytest.raises(error) as info:
        call()
    msg = str(info.value)
    key = prefix + ".".join(path)
    assert "\n" not in msg, msg
    assert msg.startswith(key), (key, value, msg)  # names the dotted key first
    assert "got" in msg or "unknown" in msg or "missing" in msg, msg


# ------------------------------------------------------------------------------ the tables
_SMALL = load_config("small")
# the mapping-valued sections, under the names the small preset gives them
CONFIG_KEYS = declared(SimulationConfig) + [
    k for name in _SMALL.materials for k in declared(MaterialConfig, ("materials", name))
] + [
    k for name in _SMALL.grains.species
    for k in declared(GrainSpecies, ("grains", "species", name))
] + [k for name in CONTACT_KEYS for k in declared(ContactCoefficients, ("contacts", name))]
SWEEP_KEYS = declared(sweep_file_model())
TRAIN_KEYS = [p for p in declared(TrainConfig) if p[0][0] != "normalize"]
TRAIN_KEYS += declared(Normalize, ("normalize",))  # the mapping branch of normalize
PROTOCOL_KEYS = declared(arguments_model(PackingProtocol, {}))
TASK_KEYS = declared(arguments_model(TaskSpec, ARGUMENT_RULES))
RUN_KEYS = declared(arguments_model(RunSpec, _RUN_RULES))


def _cases(keys):
    return [(path, v) for path, kind in keys for v in bad_values(kind)]


def _id(case) -> str:
    return f"{'.'.join(case[0]) if isinstance(case, tuple) else case}"


def test_every_input_kind_is_covered() -> None:
    # the schema's coverage, per input (also in the report): no kind is left without keys
    sizes = {
        "config": len(CONFIG_KEYS), "sweep": len(SWEEP_KEYS), "train": len(TRAIN_KEYS),
        "protocol": len(PROTOCOL_KEYS), "env": len(TASK_KEYS), "run": len(RUN_KEYS),
    }  # fmt: skip
    assert min(sizes.values()) >= 5, sizes
    assert {p[-1] for p, _ in CONFIG_KEYS} >= {"time_step", "restitution", "rule", "F0"}


@pytest.mark.parametrize(("path", "value"), _cases(CONFIG_KEYS), ids=repr)
def test_config_rejects_each_bad_value(path, value) -> None:
    _check(lambda: load_config("small", nested(path, value)), ConfigError, path, value)


SWEEP = {"preset": "small", "packing_fractions": [0.807], "omegas": [125], "F0": [0.8],
         "time_cap": 0.01}  # fmt: skip


@pytest.mark.parametrize(("path", "value"), _cases(SWEEP_KEYS), ids=repr)
def test_sweep_rejects_each_bad_value(path, value) -> None:
    raw = {**copy.deepcopy(SWEEP), **nested(path, value)}
    if path[0] == "jam":
        raw["jam"] = {path[1]: value}
    _check(lambda: sweep_from_dict(raw), SweepError, path, value)


TRAIN = yaml.safe_load((ROOT / "configs" / "ppo" / "smoke.yaml").read_text())


@pytest.mark.parametrize(("path", "value"), _cases(TRAIN_KEYS), ids=repr)
def test_training_file_rejects_each_bad_value(path, value) -> None:
    raw = copy.deepcopy(TRAIN)
    raw["normalize"] = dict(raw["normalize"]) if isinstance(raw["normalize"], dict) else {}
    node = raw
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    _check(lambda: load_train_config(raw), TrainConfigError, path, value)


@pytest.mark.parametrize(("path", "value"), _cases(PROTOCOL_KEYS), ids=repr)
def test_packing_protocol_rejects_each_bad_value(path, value) -> None:
    call = lambda: PackingProtocol.from_overrides({path[0]: value})  # noqa: E731
    _check(call, ValueError, path, value, "packing_protocol.")
    direct = lambda: PackingProtocol(**{path[0]: value})  # noqa: E731
    _check(direct, ValueError, path, value, "packing_protocol.")


@pytest.mark.parametrize(("path", "value"), _cases(TASK_KEYS), ids=repr)
def test_env_keywords_reject_each_bad_value(path, value) -> None:
    _check(lambda: TaskSpec(**{path[0]: value}), ValueError, path, value)


RUN = {"packing_fraction": 0.807, "omega": 125.0, "F0": 0.8}


@pytest.mark.parametrize(("path", "value"), _cases(RUN_KEYS), ids=repr)
def test_run_spec_rejects_each_bad_value(path, value) -> None:
    _check(lambda: RunSpec(**{**RUN, path[0]: value}), ValueError, path, value)


def test_unknown_keys_are_named_with_the_accepted_ones() -> None:
    with pytest.raises(ConfigError, match=r"^drive\.omgea: unknown key .*accepted keys: F0, omega"):
        load_config("small", {"drive": {"omgea": 1.0}})
    with pytest.raises(SweepError, match=r"^jam\.windw: unknown key"):
        sweep_from_dict({**SWEEP, "jam": {"windw": 1.0}})
    with pytest.raises(TrainConfigError, match=r"^hyperparameters\.device: unknown key"):
        load_train_config({**TRAIN, "hyperparameters": {"device": "cuda"}})
    with pytest.raises(TypeError):
        TaskSpec(bogus=1)  # a keyword the dataclass does not have: Python's own TypeError


def test_the_rule_names_come_from_the_config_tuple() -> None:
    # a rule added to BASAL_RULES is accepted everywhere without retyping it
    enum = schemas()["config"]()["$defs"]["BasalFrictionConfig"]["properties"]["rule"]
    assert tuple(enum["enum"]) == BASAL_RULES
    assert tuple(schemas()["sweep"]()["properties"]["basal_rules"]["items"]["enum"]) == BASAL_RULES


# ------------------------------------------------------------------------------ the cases
def test_the_hostile_user_cases_fail_before_any_work() -> None:
    cases = [
        (lambda: sweep_from_dict({**SWEEP, "seeds": [0.5, 0.7]}), "seeds[0]: got 0.5"),
        (lambda: sweep_from_dict({**SWEEP, "seeds": 0.5}), "seeds[0]: got 0.5"),
        (lambda: sweep_from_dict({**SWEEP, "time_cap": [0.3]}), "time_cap: got [0.3]"),
        (lambda: sweep_from_dict({**SWEEP, "packing_basal_rule": ["stop"]}), "packing_basal_rule"),
        (lambda: sweep_from_dict({**SWEEP, "packing_time_step": 1.0e-3}), "packing_time_step"),
        (lambda: sweep_from_dict({**SWEEP, "workers": -1}), "workers: got -1"),
        (lambda: TaskSpec(truncate_on_jam="False"), "truncate_on_jam: got 'False'"),
        (lambda: load_train_config({**TRAIN, "n_envs": "abc"}), "n_envs: got 'abc'"),
        (lambda: load_train_config({**TRAIN, "seed": -1}), "seed: got -1"),
        (lambda: load_train_config({**TRAIN, "hyperparameters": {"n_steps": 0}}),
         "hyperparameters.n_steps: got 0"),
        (lambda: PackingProtocol.from_overrides({"relax_chunk": 0}), "relax_chunk: got 0"),
        (lambda: PackingProtocol.from_overrides({"growth_stages": 0}), "growth_stages: got 0"),
        (lambda: PackingProtocol.from_overrides({"relax_steps": -5}), "relax_steps: got -5"),
    ]  # fmt: skip
    for call, fragment in cases:
        with pytest.raises(ValueError, match=None) as info:
            call()
        assert fragment in str(info.value), (fragment, str(info.value))


def test_run_with_a_looping_protocol_exits_2_at_once(capsys) -> None:
    args = ["run", "--phi", "0.807", "--packing-protocol", '{"relax_chunk": 0}', "--out", "x.h5"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "packing_protocol.relax_chunk: got 0; must be an integer >= 1" in err
    assert len(err.strip().splitlines()) == 1


def test_train_overwrite_with_a_bad_override_keeps_the_old_training(tmp_path, capsys) -> None:
    out = tmp_path / "ppo"
    for name in ("checkpoints", "tb"):
        (out / name).mkdir(parents=True)
    (out / "model.zip").write_bytes(b"old model")
    (out / "train_info.json").write_text("{}")
    cfg = str(ROOT / "configs" / "ppo" / "smoke.yaml")
    before = sorted(p.name for p in out.iterdir())
    code = main(["train", cfg, "--out", str(out), "--overwrite",
                 "--set", "hyperparameters.learning_rate=abc"])  # fmt: skip
    assert code == 2
    assert "hyperparameters.learning_rate: got 'abc'" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before
    assert (out / "model.zip").read_bytes() == b"old model"


def test_train_overwrite_leaves_a_folder_no_training_wrote(tmp_path, capsys) -> None:
    out = tmp_path / "mine"
    (out / "eval").mkdir(parents=True)
    (out / "config.yaml").write_text("my own file\n")
    (out / "episodes.csv").write_text("a,b\n1,2\n")
    cfg = str(ROOT / "configs" / "ppo" / "smoke.yaml")
    assert main(["train", cfg, "--out", str(out), "--overwrite", "--quiet"]) == 2
    assert "not written by undulate train" in capsys.readouterr().err
    assert (out / "config.yaml").read_text() == "my own file\n" and (out / "eval").is_dir()


def test_plots_only_on_a_missing_run_folder_changes_nothing(tmp_path, capsys) -> None:
    docs = tmp_path / "docs"
    docs.mkdir()
    table = docs / "basal_study_summary.csv"
    table.write_text("sweep,x\na,1\nb,2\n")
    args = ["basal-study", "--plots-only", "--runs", str(tmp_path / "nope"), "--docs", str(docs)]
    with pytest.raises(SystemExit, match="no finished runs"):  # exit 1 with that line
        main(args)
    assert table.read_text() == "sweep,x\na,1\nb,2\n" and sorted(docs.iterdir()) == [table]
    (tmp_path / "empty").mkdir()
    args = ["reproduce", "--plots-only", "--runs", str(tmp_path / "empty"), "--docs", str(docs)]
    assert main(args) == 2
    assert "no run files" in capsys.readouterr().err
    assert sorted(docs.iterdir()) == [table]


def test_fewer_rows_never_replace_a_table(tmp_path) -> None:
    from agents.common.outputs import ReplaceError, refuse_fewer_rows

    table = tmp_path / "t.csv"
    table.write_text("h\n1\n2\n3\n")
    with pytest.raises(ReplaceError, match="3"):
        refuse_fewer_rows(table, 2)
    with pytest.raises(ReplaceError):
        refuse_fewer_rows(tmp_path / "new.csv", 0)
    refuse_fewer_rows(table, 3)


@pytest.mark.parametrize(
    ("module", "csv_option"),
    [("force_headroom", "--csv"), ("medium_headroom", "--csv"), ("force_leaderboard", "--csv"),
     ("feedback_value", "--episodes-csv")],
)  # fmt: skip
def test_a_report_from_a_partial_csv_never_replaces_the_committed_one(
    tmp_path, monkeypatch, capsys, module, csv_option
) -> None:
    """`report --csv one_row.csv` with the default output replaced the committed report (and
    its figure) by a one-row one; it is refused before anything is written. The committed
    files are copies here: a failure of the guard writes into tmp_path, not docs/."""
    import importlib

    mod = importlib.import_module(f"agents.rl.{module}")
    committed_csv, committed_md = tmp_path / "episodes.csv", tmp_path / "report.md"
    committed_csv.write_text("policy,packing,return\na,8,0.1\na,9,0.2\nb,8,0.3\n")
    committed_md.write_text("the committed report\n")
    monkeypatch.setattr(mod, "EPISODES_CSV", committed_csv)
    monkeypatch.setattr(mod, "REPORT_MD", committed_md)
    one = tmp_path / "one.csv"
    one.write_text("".join(committed_csv.read_text().splitlines(keepends=True)[:2]))
    assert mod.main(["report", csv_option, str(one)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"python -m agents.rl.{module} report: {committed_md}: the committed "
                          f"report is made from {committed_csv} (3 rows)")  # fmt: skip
    assert f"{one} has 1; refusing" in err and len(err.strip().splitlines()) == 1
    assert committed_md.read_text() == "the committed report\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episodes.csv", "one.csv", "report.md"]


def test_cli_options_are_checked_by_type(capsys) -> None:
    for args, fragment in (
        (["basal-study", "--workers", "-1"], "--workers"),
        (["sweep", "x.yaml", "--out", "o", "--workers", "-1"], "--workers"),
        (["run", "--phi", "nan"], "--phi"),
    ):
        with pytest.raises(SystemExit) as info:
            main(args)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert fragment in err and len(err.strip().splitlines()) == 1


def test_json_schemas_are_exported_and_accept_the_bundled_files(tmp_path) -> None:
    for kind in ("config", "sweep", "train", "packing-protocol", "env"):
        out = tmp_path / f"{kind}.json"
        assert main(["schema", kind, "--out", str(out)]) == 0
        schema = json.loads(out.read_text())
        assert schema["$schema"].startswith("https://json-schema.org/")
        assert schema.get("additionalProperties") is False
    config = json.loads((tmp_path / "config.json").read_text())
    assert set(config["required"]) >= {"time_step", "drive", "packings"}
    # a file is replaced only with --overwrite; a folder or an unwritable place is one line
    mine = tmp_path / "mine.json"
    mine.write_text("my notes\n")
    assert main(["schema", "config", "--out", str(mine)]) == 2
    assert mine.read_text() == "my notes\n"
    assert main(["schema", "config", "--out", str(mine), "--overwrite"]) == 0
    assert json.loads(mine.read_text()) == config
    assert main(["schema", "config", "--out", str(tmp_path)]) == 2
    (tmp_path / "file").write_text("")
    assert main(["schema", "config", "--out", str(tmp_path / "file" / "x.json")]) == 2


# ------------------------------------------------------------------------------ a full disk
def _limited(kib: int):
    import resource

    def limit() -> None:  # the child's file-size limit, as `ulimit -f` would set it
        resource.setrlimit(resource.RLIMIT_FSIZE, (kib * 1024, kib * 1024))

    return limit


def test_a_file_size_limit_is_one_line_and_leaves_no_temp(quick_protocol_overrides, tmp_path):
    import subprocess
    import sys

    cache = tmp_path / "cache"
    from dem_core.preparation.cache import cached_packing

    cached_packing("small", 0.807, 0, PackingProtocol(**quick_protocol_overrides), cache_dir=cache)
    out = tmp_path / "out" / "run.h5"
    args = [sys.executable, "-m", "agents.cli", "run", "--phi", "0.807", "--time-cap", "0.005",
            "--cache-dir", str(cache), "--packing-protocol", json.dumps(quick_protocol_overrides),
            "--out", str(out), "--no-progress"]  # fmt: skip
    # the same run once without the limit first: Numba's on-disk cache must already hold the
    # kernels, or the limited run fails writing it (a file of Numba's, not the run's)
    warm = tmp_path / "warm.h5"
    subprocess.run([*args[:-3], "--out", str(warm), "--no-progress"], cwd=ROOT, capture_output=True,
                   timeout=600, check=True)  # fmt: skip
    res = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=600,
                         preexec_fn=_limited(16))  # fmt: skip
    assert res.returncode == 1, (res.returncode, res.stderr[-2000:])  # not 139 (SIGSEGV), 153
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == [lines[-1]] and str(out) in lines[-1] and "File too large" in lines[-1], lines
    assert sorted(p.name for p in out.parent.iterdir()) == []  # no partial file, no temp
    assert not [p for p in cache.iterdir() if ".tmp-" in p.name]


# ------------------------------------------------------------------------------ the Python API
def test_public_methods_check_their_arguments() -> None:
    import numpy as np

    import dem_core as dc
    from undulate_env.granular_intruder import GranularIntruderEnv
    from undulate_env.vector import GranularIntruderVectorEnv

    sim = dc.two_disks(velocity_1=(0.05, 0.0), velocity_2=(-0.05, 0.0), separation=0.0041)
    sim.system.intruder = 0
    env = GranularIntruderEnv()
    for call, text in (
        (lambda: sim.run(2.5), "run: n_steps: got 2.5; must be a non-negative integer"),
        (lambda: sim.run(None), "run: n_steps: got None"),
        (lambda: sim.run(-1), "run: n_steps: got -1"),
        (lambda: sim.set_drive(omega=math.nan), "set_drive: omega: got nan; must be finite"),
        (lambda: sim.set_drive(F0=np.float64(-2.0)), "set_drive: F0: got -2.0; must be >= 0"),
        (lambda: sim.set_external_force(7, 0.0, 0.0), "set_external_force: body: got 7"),
        (lambda: setattr(sim, "strips", 0), "strips: got 0"),
        (lambda: env.reset(seed=-1), "seed: got -1; must be a non-negative integer"),
        (lambda: env.reset(seed=0.5), "seed: got 0.5"),
        (lambda: env.reset(options={"packing": 99}), "options['packing']: got 99"),
        (lambda: env.reset(options=[1]), "options: got [1]; must be a mapping"),
        (lambda: GranularIntruderEnv(width=2.5), "width: got 2.5"),
        (lambda: GranularIntruderVectorEnv(num_envs=0), "num_envs: got 0"),
        (lambda: GranularIntruderVectorEnv(num_envs=2).reset(seed=[0, 0.5]), "seed[1]: got 0.5"),
    ):
        with pytest.raises(ValueError) as info:
            call()
        assert text in str(info.value), (text, str(info.value))
        assert "np.float64" not in str(info.value)
    sim.run(np.int64(2))  # numpy integers are integers
    assert sim.state.step == 2


def test_a_closed_pipe_is_not_a_traceback() -> None:
    import subprocess
    import sys

    # `undulate schema config | head -0`: the reader is gone before the command writes
    proc = subprocess.Popen([sys.executable, "-m", "agents.cli", "schema", "config"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode == 1


def test_the_committed_schemas_are_current() -> None:
    # docs/schemas/*.schema.json are for editors (e.g. a yaml-language-server `$schema` line);
    # regenerate with `undulate schema KIND --out docs/schemas/KIND.schema.json --overwrite`
    for kind, make in schemas().items():
        if kind == "env":  # keywords, not a file: not committed
            continue
        committed = json.loads((ROOT / "docs" / "schemas" / f"{kind}.schema.json").read_text())
        assert committed == json.loads(json.dumps(make())), f"regenerate docs/schemas/{kind}"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "smoke", "--set", "n_envs=1", "--set", "hyperparameters.n_steps=1"],
         "hyperparameters.n_steps: n_steps x n_envs = 1 x 1; must be > 1"),
        (["train", "smoke", "--set", "hyperparameters.batch_size=1"],
         "hyperparameters.batch_size: got 1; must be > 1 with normalize_advantage"),
        (["train", "smoke", "--seed", str(2**63)], "--seed: got '9223372036854775808'; must be"),
        (["train", "smoke", "--set", f"seed={2**64}"], "seed: got 18446744073709551616; must be"),
        (["run", "--seed", str(2**64)], "--seed: got '18446744073709551616'; must be an integer"),
    ],
)  # fmt: skip
def test_what_sb3_or_numpy_would_crash_on_is_one_line(tmp_path, capsys, argv, message) -> None:
    with contextlib.suppress(SystemExit):  # argparse's own errors exit
        assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_generic_constraint_types() -> None:
    """NonEmpty, Pair, ExactKeys and Inline: what they accept and the one line they give."""
    from dem_core.support.schema import ExactKeys, Inline, NonEmpty, Number, Pair, validate

    table = Annotated[dict[str, int], NonEmpty("entry")]
    assert validate(table, {"a": 1}) == {"a": 1}
    with pytest.raises(ValueError, match=r"^<root>: got \{\}; must define at least one entry$"):
        validate(table, {})
    pair = Pair(Number(), "numbers [a, b]")
    assert validate(pair, [1, "2.5"]) == (1.0, 2.5)
    with pytest.raises(ValueError, match=r"must be a list of 2 numbers \[a, b\]$"):
        validate(pair, [1, 2, 3])
    keyed = ExactKeys(int, ("p", "q"), "table")
    assert validate(keyed, {"q": 2, "p": 1}) == {"q": 2, "p": 1}
    with pytest.raises(ValueError, match=r"^r: unknown key 'r' in table; accepted keys: p, q$"):
        validate(keyed, {"p": 1, "q": 2, "r": 3})
    with pytest.raises(ValueError, match=r"^q: missing required key$"):
        validate(keyed, {"p": 1})

    @dataclasses.dataclass(frozen=True)
    class Wrapped:
        values: dict[str, int]

    inline = Annotated[Wrapped, Inline("values")]
    assert validate(dict[str, inline], {"w": {"a": 1}}) == {"w": Wrapped(values={"a": 1})}

    @dataclasses.dataclass(frozen=True)
    class Checked:
        values: dict[str, int]

        def __post_init__(self) -> None:  # would not run: refused
            pass

    with pytest.raises(TypeError, match="__post_init__"):
        validate(Annotated[Checked, Inline("values")], {"a": 1})
