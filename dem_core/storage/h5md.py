"""H5MD 1.1 building blocks for run files and trajectories (https://www.nongnu.org/h5md/).

An H5MD file has an ``/h5md`` group (``version`` [1, 1], ``author``, ``creator``; here also the
``units`` module with ``system = "SI"``), particle data under ``/particles/<group>/`` (a ``box``
and time-dependent elements such as ``position``: a group with ``step``, ``time`` and ``value``),
and ``/observables/``. Every dataset of a physical quantity carries a ``unit`` attribute in the
units module's notation (``"m s-1"``, ``"N"``, ``"1"`` for a dimensionless ratio); counts, flags
and indices carry none.

The author is ``$UNDULATE_AUTHOR`` if set, else the login name.
"""

from __future__ import annotations

import getpass
import os
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any, NamedTuple

import h5py
import numpy as np

H5MD_VERSION = (1, 1)
UNITS_MODULE_VERSION = (1, 0)
#: Environment variable naming the author written into ``/h5md/author``.
AUTHOR_ENV = "UNDULATE_AUTHOR"
CREATOR = "undulate"

#: Units of the bodies' state, by H5MD element name.
STATE_UNITS: dict[str, str] = {
    "position": "m",
    "velocity": "m s-1",
    "omega": "rad s-1",
    "force": "N",
    "drive_force": "N",
    "contact_force": "N",
    "radius": "m",
    "mass": "kg",
}


def author() -> str:
    """The name written as the file's H5MD author."""
    name = os.environ.get(AUTHOR_ENV, "").strip()
    if name:
        return name
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry (some containers)
        return "unknown"


def write_header(f: h5py.File, creator_version: str) -> None:
    """``/h5md`` with version, author, creator and the units module."""
    h5md = f.create_group("h5md")
    h5md.attrs["version"] = np.array(H5MD_VERSION, dtype=np.int32)
    h5md.create_group("author").attrs["name"] = author()
    creator = h5md.create_group("creator")
    creator.attrs["name"] = CREATOR
    creator.attrs["version"] = str(creator_version)
    units = h5md.create_group("modules").create_group("units")
    units.attrs["version"] = np.array(UNITS_MODULE_VERSION, dtype=np.int32)
    units.attrs["system"] = "SI"


def is_h5md(f: h5py.File) -> bool:
    return "h5md" in f and "version" in f["h5md"].attrs


def set_unit(ds: h5py.Dataset, unit: str | None) -> h5py.Dataset:
    if unit is not None:
        ds.attrs["unit"] = unit
    return ds


def write_box(group: h5py.Group, box: tuple[float, float, float, float] | None) -> h5py.Group:
    """``box`` of a particles group: 2-D, walls on every side (boundary ``none``)."""
    g = group.create_group("box")
    g.attrs["dimension"] = np.int32(2)
    g.attrs["boundary"] = np.array([b"none", b"none"])
    if box is not None:
        x_lo, x_hi, y_lo, y_hi = box
        set_unit(g.create_dataset("edges", data=np.array([x_hi - x_lo, y_hi - y_lo])), "m")
        set_unit(g.create_dataset("offset", data=np.array([x_lo, y_lo])), "m")
    return g


def write_fixed(group: h5py.Group, name: str, data: Any, unit: str | None, **kw) -> h5py.Dataset:
    """A time-independent element: one dataset."""
    return set_unit(group.create_dataset(name, data=data, **kw), unit)


def write_series(
    group: h5py.Group,
    name: str,
    value: np.ndarray,
    unit: str | None,
    *,
    step: np.ndarray | h5py.Dataset,
    time: np.ndarray | h5py.Dataset,
    **kw,
) -> h5py.Group:
    """A time-dependent element ``name/{step, time, value}``.

    ``step`` and ``time`` given as datasets are hard-linked (one pair shared by the elements of
    one sampling, which H5MD allows); given as arrays they are written here.
    """
    g = group.create_group(name)
    if isinstance(step, h5py.Dataset):
        g["step"] = step
    else:
        g.create_dataset("step", data=np.asarray(step, dtype=np.int64))
    if isinstance(time, h5py.Dataset):
        g["time"] = time
    else:
        set_unit(g.create_dataset("time", data=np.asarray(time, dtype=np.float64)), "s")
    set_unit(g.create_dataset("value", data=value, **kw), unit)
    return g


#: One element of a sampling (:func:`write_sampling`) or of a set of fixed elements
#: (:func:`write_fixed_elements`): name, value, unit (None: none), ``create_dataset`` options.
Element = tuple[str, Any, "str | None", Mapping[str, Any]]


def write_sampling(
    group: h5py.Group,
    elements: Sequence[Element],
    *,
    step: np.ndarray | h5py.Dataset,
    time: np.ndarray | h5py.Dataset,
) -> h5py.Group:
    """Time-dependent elements sampled together, written at once (:func:`write_series` each, in
    order): the first element's ``step`` and ``time`` are written (or linked, given as datasets)
    and the others hard-link them, one axis per sampling. Returns the first element's group."""
    first = None
    for name, value, unit, kw in elements:
        g = write_series(group, name, value, unit, step=step, time=time, **kw)
        if first is None:
            first, step, time = g, g["step"], g["time"]
    if first is None:
        raise ValueError("write_sampling: no elements")
    return first


def write_fixed_elements(group: h5py.Group, elements: Sequence[Element]) -> None:
    """Time-independent elements written at once (:func:`write_fixed` each, in order)."""
    for name, value, unit, kw in elements:
        write_fixed(group, name, value, unit, **kw)


def write_scalars(group: h5py.Group, values: Mapping[str, Any], units: Mapping[str, str | None]):
    """Scalar observables, one dataset each, with the unit that ``units`` gives (none if absent:
    :func:`missing_units` lets a test catch a new quantity that was given no unit)."""
    for name, v in values.items():
        write_fixed(group, name, v, units.get(name))


_EMPTY: Mapping[str, Any] = MappingProxyType({})


class Sampling(NamedTuple):
    """Time-dependent elements sampled together on one ``step``/``time`` axis
    (:func:`write_sampling`)."""

    elements: Sequence[Element]
    step: Any
    time: Any


class Box(NamedTuple):
    """A particles group's ``box`` (:func:`write_box`): its walls (None: none)."""

    walls: tuple[float, float, float, float] | None


class Group(NamedTuple):
    """One group of a file's :class:`Layout`, at ``path``: its box (a particles group's), its
    samplings, fixed elements, scalar observables (with ``units``) and attributes, written in
    that order."""

    path: str
    box: Box | None = None
    samplings: Sequence[Sampling] = ()
    fixed: Sequence[Element] = ()
    scalars: Mapping[str, Any] = _EMPTY
    units: Mapping[str, str | None] = _EMPTY
    attrs: Mapping[str, Any] = _EMPTY


class Layout(NamedTuple):
    """A whole H5MD file as data: the header's creator version, the groups in order, then the
    root attributes in order (:func:`write_layout`)."""

    creator_version: str
    groups: Sequence[Group]
    attrs: Mapping[str, Any] = _EMPTY


def write_layout(f: h5py.File, layout: Layout) -> None:
    """Write ``layout`` into ``f``: the ``/h5md`` header, each group, the root attributes."""
    write_header(f, layout.creator_version)
    for spec in layout.groups:
        group = f.create_group(spec.path)
        if spec.box is not None:
            write_box(group, spec.box.walls)
        for sampling in spec.samplings:
            write_sampling(group, sampling.elements, step=sampling.step, time=sampling.time)
        write_fixed_elements(group, spec.fixed)
        write_scalars(group, spec.scalars, spec.units)
        group.attrs.update(spec.attrs)
    f.attrs.update(layout.attrs)


def missing_units(group: h5py.Group, counts: frozenset[str] = frozenset()) -> list[str]:
    """Datasets under ``group`` of a float type without a ``unit`` (``step`` and names in
    ``counts`` excepted): the physical quantities a file leaves unlabelled."""
    out: list[str] = []

    def visit(name: str, obj: Any) -> None:
        base = name.rsplit("/", 1)[-1]
        if not isinstance(obj, h5py.Dataset) or base == "step" or base in counts:
            return
        if obj.dtype.kind == "f" and "unit" not in obj.attrs:
            out.append(obj.name)

    group.visititems(visit)
    return out


__all__ = [
    "AUTHOR_ENV",
    "CREATOR",
    "Box",
    "Group",
    "Layout",
    "Sampling",
    "H5MD_VERSION",
    "STATE_UNITS",
    "author",
    "is_h5md",
    "missing_units",
    "set_unit",
    "write_box",
    "Element",
    "write_fixed",
    "write_fixed_elements",
    "write_header",
    "write_layout",
    "write_scalars",
    "write_sampling",
    "write_series",
]
