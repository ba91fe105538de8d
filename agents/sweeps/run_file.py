"""The run file: the HDF5 layout of one run (H5MD 1.1), written once and read back.

:func:`agents.sweeps.run.execute` gathers what a run measured into a :class:`RunRecord` and
writes it with :func:`write_run_file`; the sweep, the plots and the reports read it back with
:func:`validate_run_file` (its summary row, if the file is finished and intact) and
:func:`load_run` (everything, as nested dicts). The layout (docs/outputs.md):

* ``particles/intruder``: the intruder's series, sampled every ``sample_every`` steps: position,
  velocity, resultant force (``force``), drive force, contact force, and whether basal friction
  held it;
* ``particles/all``: the final position, radius and species of every body;
* ``observables/intruder``: the near-intruder series (every ``contact_every`` steps) and the
  speed histogram; ``observables/metrics`` and ``observables/energy``: the run's metrics and
  energy ledger, each with its unit;
* root attributes: the run's parameters, labels and provenance, ``content_sha256`` (a digest of
  the intruder, near-intruder and final groups) and, written last, ``complete``.

Files of format version 1 (before H5MD: ``series/``, ``histogram``, ``final``, ``metrics`` and
``energy`` groups) are still read.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from dem_core.measurement.observables import N_SECTORS
from dem_core.storage import h5md
from dem_core.support.files import write_bytes_atomic
from dem_core.support.hashing import content_hash

from . import metrics as M

if TYPE_CHECKING:  # only named in a signature: the run imports this module, not the reverse
    from .run import RunSpec

RUN_FORMAT = "undulate-run"
RUN_FORMAT_VERSION = 2  # 2: H5MD 1.1 layout; 1 (no /h5md group) is still read

#: The intruder's sampled quantities (besides ``step`` and ``held``), in the order a sample
#: produces them: time, position, velocity, drive force, contact force, resultant force.
INTRUDER_SERIES = ("time", "x", "y", "vx", "vy", "fhx", "fhy", "fcx", "fcy", "frx", "fry")
#: The near-intruder observables' scalar series (besides ``step`` and the ``sectors`` rows).
CONTACT_SERIES = ("time", "x", "y", "grain_contacts", "local_packing_fraction", "Z")

#: The groups a run file's ``content_sha256`` covers, in order.
HASHED = ("intruder", "contacts", "final")

#: Columns of a sweep's summary table: one row per run file (:func:`summary_row`).
SUMMARY_COLUMNS = (
    "run_id", "preset", "packing_fraction", "omega", "F0", "seed", "policy", "basal_rule",
    "intruder_basal_rule", "packing_basal_rule", "initial_speed", "outcome",
    "reduced_domain", "time_cap", "time_capped", "delta_s", "delta_s_path", "delta_x", "delta_t",
    "mean_velocity", "mean_velocity_path", "first_breakout_time", "unheld_fraction",
    "max_speed_per_step", "fast_sample_fraction", "n_bursts", "mean_burst_duration",
    "W_applied", "W_res", "W_diss", "drag_x", "mean_grain_contacts",
    "mean_local_packing_fraction", "mean_Z", "energy_balance_error", "n_bodies", "steps",
    "wall_time_s", "particle_steps_per_s", "code_version", "error", "file",
)  # fmt: skip


# ------------------------------------------------------------------------------ in memory
def series_arrays(intr: Mapping[str, list]) -> dict[str, np.ndarray]:
    """The intruder's sampled lists as the file's arrays (float64; ``step`` int64, ``held``
    uint8)."""
    series = {k: np.asarray(v, dtype=np.float64) for k, v in intr.items() if k != "step"}
    series["step"] = np.asarray(intr["step"], dtype=np.int64)
    series["held"] = np.asarray(intr["held"], dtype=np.uint8)
    return series


def contact_arrays(cont: Mapping[str, list]) -> dict[str, np.ndarray]:
    """The near-intruder sampled lists as the file's arrays (``sectors``: one row per sample)."""
    out = {k: np.asarray(cont[k], dtype=np.float64) for k in CONTACT_SERIES}
    out["step"] = np.asarray(cont["step"], dtype=np.int64)
    out["grain_contacts"] = np.asarray(cont["grain_contacts"], dtype=np.int64)
    sectors = cont["sectors"]
    out["sectors"] = np.asarray(sectors, dtype=np.float64) if sectors else np.zeros((0, N_SECTORS))
    return out


@dataclass(frozen=True)
class RunRecord:
    """Everything a run file holds: the root attributes, the metrics and energy ledger, the
    intruder's and near-intruder series (:func:`series_arrays`, :func:`contact_arrays`), the speed
    histogram, the final state of every body (``x``, ``y``, ``radius``, ``kind``) and the box's
    walls (the H5MD box, not an attribute)."""

    attrs: Mapping[str, Any]
    metrics: Mapping[str, Any]
    energy: Mapping[str, Any]
    intruder: Mapping[str, np.ndarray]
    contacts: Mapping[str, np.ndarray]
    histogram_counts: np.ndarray
    histogram_edges: np.ndarray
    final: Mapping[str, np.ndarray]
    box: Any

    @property
    def content_sha256(self) -> str:
        """The digest of the groups :data:`HASHED` names, as ``validate_run_file`` checks it."""
        return content_hash(self.intruder, self.contacts, self.final)


def label(
    reduced_domain: bool,
    time_capped: bool,
    time_cap: float,
    basal_rule: str = "coulomb",
    intruder_basal_rule: str | None = None,
) -> str:
    """Human-readable honesty label of a run (its ``label`` attribute)."""
    parts = ["reduced domain (not the paper's box)" if reduced_domain else "paper domain"]
    if time_capped:
        parts.append(f"time-capped at {time_cap:g} s (did not finish)")
    rules = (basal_rule,) if intruder_basal_rule is None else (basal_rule, intruder_basal_rule)
    dt_note = "" if all(r == "coulomb" for r in rules) else " (dt-dependent)"
    if intruder_basal_rule is None:
        parts.append(f"basal rule {basal_rule}{dt_note}")
    else:
        parts.append(f"basal rule {basal_rule} (grains), {intruder_basal_rule} (intruder)"
                     f"{dt_note}")  # fmt: skip
    return ", ".join(parts)


# ------------------------------------------------------------------------------ writing
#: Near-intruder series: (H5MD element name, key of the in-memory series, unit).
_NEAR_INTRUDER = (
    ("grain_contacts", "grain_contacts", None),
    ("local_packing_fraction", "local_packing_fraction", "1"),
    ("coordination_number", "Z", "1"),
    ("contact_force_sectors", "sectors", "N"),
)
#: Intruder vector series: (H5MD element name, x key, y key, unit); ``force`` is the resultant.
_INTRUDER_VECTORS = (
    ("position", "x", "y", "m"),
    ("velocity", "vx", "vy", "m s-1"),
    ("force", "frx", "fry", "N"),
    ("drive_force", "fhx", "fhy", "N"),
    ("contact_force", "fcx", "fcy", "N"),
)
_GZ = {"compression": "gzip", "shuffle": True}


def write_run_file(path: str | os.PathLike[str], record: RunRecord) -> None:
    """Write ``record`` to ``path`` (format version 2), atomically: never half-written.

    The file is built in memory from its layout (:func:`run_layout`, written by
    :func:`dem_core.storage.h5md.write_layout` in one call) and written out at once, as
    :func:`dem_core.support.files.write_hdf5_atomic` does (a full disk is one ``OSError`` naming
    ``path``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    layout = run_layout(record)
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        h5md.write_layout(f, layout)
    write_bytes_atomic(path, buffer.getbuffer())


def run_layout(record: RunRecord) -> h5md.Layout:
    """The run file as data: the H5MD groups of the module docstring, then the root attributes
    (lists as float64 arrays), ``content_sha256`` and, last, ``complete``."""
    attrs = {k: np.asarray(v, dtype=np.float64) if isinstance(v, (list, tuple)) else v
             for k, v in record.attrs.items()}  # fmt: skip
    attrs["content_sha256"] = record.content_sha256
    attrs["complete"] = True  # last: a file without it is not a finished run
    groups = (_intruder_group(record), _bodies_group(record), *_observables_groups(record))
    return h5md.Layout(record.attrs["code_version"], groups, attrs)


def _intruder_group(record: RunRecord) -> h5md.Group:
    """``particles/intruder``: the vector series (shape (T, 1 body, 2)) on one step/time axis."""
    series = record.intruder
    elements = [(name, np.stack([series[kx], series[ky]], axis=-1)[:, None, :], unit, _GZ)
                for name, kx, ky, unit in _INTRUDER_VECTORS]  # fmt: skip
    elements.append(("basal_held", series["held"][:, None], None, {}))
    return h5md.Group(
        "particles/intruder", box=h5md.Box(record.box),
        samplings=[h5md.Sampling(elements, step=series["step"], time=series["time"])],
        attrs={"sample_every": record.attrs["sample_every"]},
    )  # fmt: skip


def _bodies_group(record: RunRecord) -> h5md.Group:
    """``particles/all``: one frame of every body's position; radius and species."""
    final, attrs = record.final, record.attrs
    value = np.stack([final["x"], final["y"]], axis=-1)[None]  # (1 frame, N, 2)
    position = h5md.Sampling([("position", value, "m", _GZ)], step=[attrs["steps"]],
                             time=[attrs["physical_time"]])  # fmt: skip
    fixed = [("radius", final["radius"], "m", _GZ), ("species", final["kind"], None, _GZ)]
    return h5md.Group("particles/all", box=h5md.Box(record.box), samplings=[position],
                      fixed=fixed)  # fmt: skip


def _observables_groups(record: RunRecord) -> tuple[h5md.Group, ...]:
    """``observables``: the near-intruder series and histogram, the metrics, the ledger."""
    contacts, attrs, energy = record.contacts, record.attrs, record.energy
    position = np.stack([contacts["x"], contacts["y"]], axis=-1)
    elements = [
        ("position", position, "m", _GZ),
        *((name, contacts[key], unit, _GZ) for name, key, unit in _NEAR_INTRUDER),
    ]
    near = h5md.Group(
        "observables/intruder",
        samplings=[h5md.Sampling(elements, step=contacts["step"], time=contacts["time"])],
        fixed=[("speed_histogram_counts", record.histogram_counts, None, {}),
               ("speed_histogram_edges", record.histogram_edges, "m s-1", {})],
        attrs={"sector_radius": attrs["sector_radius"], "z_radius": attrs["z_radius"],
               "n_sectors": N_SECTORS},
    )  # fmt: skip
    # the ledger's entries are energies (J) but the relative balance error
    energy_units = {k: "1" if k.startswith("relative") else "J" for k in energy}
    return (
        near,
        h5md.Group("observables/metrics", scalars=record.metrics, units=M.METRIC_UNITS),
        h5md.Group("observables/energy", scalars=energy, units=energy_units),
    )


# ------------------------------------------------------------------------------ reading
def _read_parts(f: h5py.File) -> dict[str, dict[str, Any]]:
    """The in-memory groups of a run file of either format version: ``intruder``, ``contacts``
    and ``final`` (the arrays its content hash covers), ``histogram``, ``metrics``, ``energy``."""
    if not h5md.is_h5md(f):  # format version 1 (before H5MD)
        out = {
            key: {k: f[f"{name}/{k}"][()] for k in f[name]}
            for key, name in (
                ("intruder", "series/intruder"), ("contacts", "series/contacts"),
                ("histogram", "histogram"), ("final", "final"),
            )
        }  # fmt: skip
        for name in ("metrics", "energy"):
            out[name] = {k: plain(v) for k, v in f[name].attrs.items()}
        return out
    intr = f["particles/intruder"]
    series: dict[str, Any] = {"time": intr["position/time"][()], "step": intr["position/step"][()]}
    for name, kx, ky, _ in _INTRUDER_VECTORS:
        v = intr[f"{name}/value"][()]
        series[kx], series[ky] = v[:, 0, 0], v[:, 0, 1]
    series["held"] = intr["basal_held/value"][()][:, 0]
    near = f["observables/intruder"]
    pos = near["position/value"][()]
    contacts: dict[str, Any] = {"time": near["position/time"][()],
                                "step": near["position/step"][()], "x": pos[:, 0], "y": pos[:, 1]}
    for name, key, _ in _NEAR_INTRUDER:
        contacts[key] = near[f"{name}/value"][()]
    body = f["particles/all"]
    p = body["position/value"][()][-1]
    final = {"x": p[:, 0].copy(), "y": p[:, 1].copy(), "radius": body["radius"][()],
             "kind": body["species"][()]}  # fmt: skip
    hist = {"counts": near["speed_histogram_counts"][()],
            "edges": near["speed_histogram_edges"][()]}  # fmt: skip
    out = {"intruder": series, "contacts": contacts, "final": final, "histogram": hist}
    for name in ("metrics", "energy"):
        out[name] = {k: plain(ds[()]) for k, ds in f[f"observables/{name}"].items()}
    return out


def plain(v: Any) -> Any:
    """An HDF5 attribute or scalar as plain Python (bytes decoded, numpy scalars unwrapped)."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def is_failed(row: Mapping[str, Any]) -> bool:
    """Whether a summary row is a run that blew up (outcome ``error``; the reason in ``error``)."""
    return row.get("outcome") == M.ERROR


def summary_row(
    attrs: Mapping[str, Any], met: Mapping[str, Any], path: str | os.PathLike[str] | None
) -> dict[str, Any]:
    """One flat row of the sweep summary table (:data:`SUMMARY_COLUMNS`)."""
    row = {k: attrs[k] for k in SUMMARY_COLUMNS if k in attrs}
    row.update({k: met[k] for k in SUMMARY_COLUMNS if k in met})
    row["file"] = "" if path is None else Path(path).name
    return {k: plain(row.get(k, "")) for k in SUMMARY_COLUMNS}


def validate_run_file(path: str | os.PathLike[str], spec: RunSpec | None = None) -> dict | None:
    """The summary row of a finished, intact run file (matching ``spec`` if given), else None."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            a = {k: plain(v) for k, v in f.attrs.items()}
            if a.get("format") != RUN_FORMAT or not a.get("complete", False):
                return None
            if spec is not None and a.get("run_key") != spec.key:
                return None
            parts = _read_parts(f)
            if content_hash(*(parts[k] for k in HASHED)) != a.get("content_sha256"):
                return None
    except (OSError, KeyError, ValueError, RuntimeError, IndexError):
        return None
    return summary_row(a, parts["metrics"], path)


def load_run(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A run file (either format version) as nested dicts: ``attrs``, ``metrics``, ``energy``,
    ``intruder``, ``contacts``, ``histogram``, ``final`` (arrays) and ``spec`` (decoded)."""
    with h5py.File(path, "r") as f:
        out: dict[str, Any] = {"attrs": {k: plain(v) for k, v in f.attrs.items()}}
        out.update(_read_parts(f))
    out["spec"] = json.loads(out["attrs"]["spec_json"])
    out["path"] = str(path)
    return out


__all__ = [
    "CONTACT_SERIES",
    "HASHED",
    "INTRUDER_SERIES",
    "RUN_FORMAT",
    "RUN_FORMAT_VERSION",
    "SUMMARY_COLUMNS",
    "RunRecord",
    "contact_arrays",
    "is_failed",
    "label",
    "load_run",
    "plain",
    "run_layout",
    "series_arrays",
    "summary_row",
    "validate_run_file",
    "write_run_file",
]
