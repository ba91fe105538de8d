"""Declarative schemas of every user input, on pydantic v2, and the one error line they give.

Each input (a simulation config, a sweep file, a training file and its ``--set`` overrides, the
env's keywords, the packing protocol, the command-line options) is declared once, as typed fields
built from the constrained types here; :func:`validate` checks a value against one and turns the
first problem into one line, ``<dotted.key>: got <value>; <what is accepted>``, in the words of
:mod:`dem_core.support.validation`. :func:`json_schema` exports the same declaration as JSON Schema,
so that an editor can check a YAML file as it is typed.

The types are strict: a string is not a bool, 0.5 is not an integer, a list is not a scalar, NaN
and infinities are not numbers; numeric strings are numbers (PyYAML reads ``1e-3`` as a string).
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import os
import re
import types
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Annotated, Any, Literal, TypeVar

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    SkipValidation,
    TypeAdapter,
    ValidationError,
    create_model,
)
from pydantic_core import core_schema

from .validation import parse_number

E = TypeVar("E", bound=Exception)

#: The configuration of every declared model: unknown keys are errors, values are not coerced.
STRICT = ConfigDict(extra="forbid", arbitrary_types_allowed=True)


class Strict(BaseModel):
    """Base of the declared input models (unknown keys rejected, frozen)."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


class Invalid(ValueError):
    """Raised by a validator of this module: its message is the requirement, said once."""


class KeyProblem(Invalid):
    """A problem with one key of a mapping (unknown, missing): the message names that key."""

    def __init__(self, key: Any, problem: str) -> None:
        super().__init__(problem)
        self.key = key


def invalid(problem: str) -> Invalid:
    """The error a validator raises: ``problem`` is the requirement (``"must be > 0"``)."""
    return Invalid(problem)


# ------------------------------------------------------------------------------ constrained types


@dataclasses.dataclass(frozen=True)
class Kind:
    """What a constrained type accepts, kept in its metadata (the table-driven tests read it)."""

    kind: str  # "number", "integer", "flag", "choice", "name", "text", "list"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    optional: bool = False
    choices: tuple = ()
    item: Any = None
    scalar: bool = False  # a list that also takes one bare item


@dataclasses.dataclass(frozen=True)
class JsonSchemaExtra:
    """Keys added to a type's JSON Schema (``{"exclusiveMinimum": 0.0}``), with no effect on
    validation: the type's own check says what is accepted, in this module's words.

    Used instead of ``Field(gt=...)`` in the shared types below because pydantic before 2.7
    copies a ``FieldInfo`` in ``Annotated`` metadata shallowly and writes a field's default into
    the shared original: a memoised type used by a defaulted field then renders every later
    field of that type as optional (and with that default) in the JSON Schema. A frozen marker
    holds nothing a field can write into.
    """

    items: tuple[tuple[str, Any], ...]  # a list as a tuple: the marker stays hashable

    def __get_pydantic_json_schema__(self, core_schema: Any, handler: Any) -> dict[str, Any]:
        schema = handler(core_schema)
        schema.update((k, list(v) if isinstance(v, tuple) else v) for k, v in self.items)
        return schema


def _json(**items: Any) -> JsonSchemaExtra:
    return JsonSchemaExtra(tuple(items.items()))


#: The type factories below are memoised on their arguments (``typed``: 0 and 0.0 are kept apart,
#: as their messages differ): a call site may build its type at each call, ``Integer(1, n)``, and
#: get the same object back, so :func:`adapter`'s cache holds one adapter per distinct type
#: instead of one per call.
_factory = functools.lru_cache(maxsize=None, typed=True)


@_factory
def Number(  # noqa: N802 (a type factory, named like a type)
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    optional: bool = False,
) -> Any:
    """A finite float in the range (``optional``: or None); ints and numeric strings accepted."""

    def check(value: Any) -> float | None:
        if value is None and optional:
            return None
        number, problem = parse_number(value, lo, hi, lo_open=lo_open, hi_open=hi_open)
        if problem is not None:
            raise invalid(problem)
        return number

    bounds: dict[str, float] = {}
    if lo is not None:
        bounds["exclusiveMinimum" if lo_open else "minimum"] = lo
    if hi is not None:
        bounds["exclusiveMaximum" if hi_open else "maximum"] = hi
    base = Annotated[float, _json(**bounds)] if bounds else float
    kind = Kind("number", lo, hi, lo_open, hi_open, optional)
    return Annotated[(base | None) if optional else base, BeforeValidator(check), kind]


#: The largest random seed: what numpy's legacy generator, and SB3 and optuna through it, accept.
MAX_SEED = 2**32 - 1


def integer_requirement(lo: int | None = None, hi: int | None = None) -> str:
    """``"must be an integer >= 1"`` and the like (``"a non-negative integer"`` for lo = 0)."""
    if lo == 0 and hi is None:
        return "must be a non-negative integer"
    if lo is not None and hi is not None:
        return f"must be an integer in [{lo}, {hi}]"
    if lo is not None:
        return f"must be an integer >= {lo}"
    if hi is not None:
        return f"must be an integer <= {hi}"
    return "must be an integer"


def check_integer(value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int in [lo, hi] (not a bool, not a float such as 0.5 or 2.0), else
    :class:`Invalid` with the requirement."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise invalid(integer_requirement(lo, hi))
    value = int(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise invalid(integer_requirement(lo, hi))
    return value


@_factory
def Integer(lo: int | None = None, hi: int | None = None, *, optional: bool = False) -> Any:  # noqa: N802
    """An integer in [lo, hi] (``optional``: or None)."""

    def check(value: Any) -> int | None:
        if value is None and optional:
            return None
        try:
            return check_integer(value, lo, hi)
        except Invalid as exc:
            raise invalid(str(exc)) from None

    bounds = {"minimum": lo} if lo is not None else {}
    bounds |= {"maximum": hi} if hi is not None else {}
    base = Annotated[int, _json(**bounds)] if bounds else int
    kind = Kind("integer", lo, hi, optional=optional)
    return Annotated[(base | None) if optional else base, BeforeValidator(check), kind]


def _check_flag(value: Any) -> bool:
    if not isinstance(value, bool):
        raise invalid("must be a boolean (true or false)")
    return value


#: A boolean: ``true`` or ``false``, never the string ``"False"`` or the number 0.
Flag = Annotated[bool, BeforeValidator(_check_flag), Kind("flag")]


def one_of(values: Iterable[Any]) -> str:
    return "must be one of " + ", ".join(repr(v) for v in values)


def Choice(values: Sequence[str], *, optional: bool = False) -> Any:  # noqa: N802
    """One of ``values`` (the tuple itself, e.g. :data:`dem_core.physics.basal.BASAL_RULES`)."""
    return _choice(tuple(values), optional)


@_factory
def _choice(values: tuple[str, ...], optional: bool) -> Any:
    def check(value: Any) -> str | None:
        if value is None and optional:
            return None
        if not isinstance(value, str) or value not in values:
            raise invalid(one_of(values))
        return value

    base = Literal[values]  # type: ignore[valid-type]
    kind = Kind("choice", optional=optional, choices=values)
    return Annotated[(base | None) if optional else base, BeforeValidator(check), kind]


def _check_name(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise invalid("must be a non-empty string")
    return value


#: A non-empty string.
Name = Annotated[str, _json(minLength=1), BeforeValidator(_check_name), Kind("name")]


def _check_text(value: Any) -> str:
    if not isinstance(value, str):
        raise invalid("must be a string")
    return value


#: Any string (not a number written for one).
Text = Annotated[str, BeforeValidator(_check_text), Kind("text")]


def _check_path(value: Any) -> str | None:
    if value is None:
        return None
    if not isinstance(value, (str, os.PathLike)) or not str(value).strip():
        raise invalid("must be a path (a non-empty string) or null")
    return str(value)


#: A file or folder path (a string or ``os.PathLike``), or None.
OptionalPath = Annotated[str | None, BeforeValidator(_check_path)]


def _check_mapping(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise invalid("must be a mapping")
    return dict(value)


#: A mapping whose entries another schema checks (``None`` reads as empty).
AnyMapping = Annotated[dict[str, Any], BeforeValidator(_check_mapping)]


@_factory
def List(item: Any, *, min_length: int = 1, scalar: bool = False) -> Any:  # noqa: N802
    """A list (or tuple) of ``item``, at least ``min_length`` long. A scalar is not a list, but
    with ``scalar`` one bare item stands for a list of one (``F0: 0.8`` as ``F0: [0.8]``)."""

    def check(value: Any) -> tuple:
        if scalar and (
            isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, Mapping))
        ):
            value = [value]
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
            raise invalid("must be a list")
        if len(value) < min_length:
            need = "must not be empty" if min_length == 1 else f"needs >= {min_length} items"
            raise invalid(need)
        return tuple(value)

    return Annotated[
        tuple[item, ...],
        _json(minItems=min_length),  # MinLen would report twice
        BeforeValidator(check),
        Kind("list", lo=min_length, item=item, scalar=scalar),
    ]


@_factory
def Deferred(tp: Any) -> Any:  # noqa: N802
    """``tp`` declared, not checked: the schema passes the value on as it is, its JSON Schema and
    :class:`Kind` stay ``tp``'s.

    For a value whose one check needs more than the schema holds (a configuration's time step
    against its contact times, a task's packing fraction against the preset's table): the
    function that makes that check checks ``tp`` first, in the same words
    (:func:`validate` of ``tp`` under the field's name), so the value is checked once, there,
    and the schema does not check its type and range a first time.
    """
    return SkipValidation[tp]


@_factory
def NonEmpty(what: str) -> BeforeValidator:  # noqa: N802
    """A mapping's constraint: it holds at least one entry (``what``: an entry, as the message
    names it). Metadata for a mapping type: ``Annotated[dict[Name, X], NonEmpty("species")]``."""

    def check(value: Any) -> Any:
        if isinstance(value, Mapping) and not value:
            raise invalid(f"must define at least one {what}")
        return value

    return BeforeValidator(check)


@_factory
def Pair(item: Any, what: str) -> Any:  # noqa: N802
    """Two ``item``, given as a list (or tuple) of length 2, as a tuple; ``what`` says what the
    list holds in the message (``"numbers [x, y]"``)."""

    def check(value: Any) -> tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
            raise invalid(f"must be a list of 2 {what}")
        return tuple(value)

    return Annotated[tuple[item, item], BeforeValidator(check)]


@_factory
def ExactKeys(item: Any, keys: tuple[str, ...], where: str) -> Any:  # noqa: N802
    """A mapping of ``item`` whose keys are exactly ``keys``: an unknown or a missing key is
    named (``where``: the mapping, as the message names it)."""
    accepted = f"accepted keys: {', '.join(keys)}"

    def check(value: Any) -> Any:
        if isinstance(value, Mapping):
            for key in value:
                if key not in keys:
                    raise KeyProblem(key, f"unknown key {key!r} in {where}; {accepted}")
            for key in keys:
                if key not in value:
                    raise KeyProblem(key, "missing required key")
        return value

    return Annotated[
        dict[str, item],
        BeforeValidator(check),
        _json(required=tuple(keys), additionalProperties=False),
    ]


@dataclasses.dataclass(frozen=True)
class Inline:
    """A one-field dataclass written as that field's value alone: ``Annotated[Counts,
    Inline("counts")]`` reads ``{small: 5131}`` as ``Counts(counts={small: 5131})``, the value
    validated by the field's declared type and its errors located at the value (no ``counts``
    in the dotted key).

    pydantic builds the instance as it builds every dataclass it validates, without calling the
    class's ``__init__`` (a validation calls no code of the class's module back); a class with a
    ``__post_init__`` is refused, since it would not run.
    """

    field: str

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> Any:
        if not dataclasses.is_dataclass(source) or hasattr(source, "__post_init__"):
            raise TypeError(f"Inline: {source!r} is not a dataclass without __post_init__")
        names = [f.name for f in dataclasses.fields(source)]
        if names != [self.field]:
            raise TypeError(f"Inline({self.field!r}): {source.__name__} has fields {names}")
        value = typing.get_type_hints(source, include_extras=True)[self.field]
        # the value checked by its type first, so that its errors are located at it; then
        # pydantic's dataclass schema builds the instance from it, unchecked again (any)
        field = core_schema.dataclass_field(self.field, core_schema.any_schema())
        build = core_schema.dataclass_schema(
            source, core_schema.dataclass_args_schema(source.__name__, [field]), [self.field]
        )
        wrap = core_schema.no_info_plain_validator_function(functools.partial(_as, self.field))
        return core_schema.chain_schema([handler.generate_schema(value), wrap, build])


def _as(name: str, value: Any) -> dict[str, Any]:
    return {name: value}


# ------------------------------------------------------------------------------ errors


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers, so that messages read ``0.5``, not ``np.float64(0.5)``."""
    item = getattr(value, "item", None)
    if item is not None and getattr(value, "shape", None) == ():
        try:
            return item()
        except (TypeError, ValueError):
            return value
    return value


def shown(value: Any, limit: int = 80) -> str:
    """``repr`` of a value for an error line, plain numbers, cut at ``limit`` characters."""
    text = repr(_plain(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


_TAG = re.compile(r"^[a-z_-]+\[.*\]$|^(int|float|str|bool|none|dict|list|tuple|literal)$")


def dotted(loc: Sequence[Any], prefix: str = "") -> str:
    """``("intruder", "start", 0)`` -> ``intruder.start[0]`` (union and validator tags dropped)."""
    out = prefix
    for part in loc:
        if isinstance(part, int) and not isinstance(part, bool):
            out += f"[{part}]"
        elif part == "[key]":
            out += " key"
        elif isinstance(part, str) and _TAG.match(part):
            continue
        else:
            out = f"{out}.{part}" if out else str(part)
    return out or "<root>"


def _strip(tp: Any) -> Any:
    """The type under Annotated and Optional."""
    while True:
        if typing.get_origin(tp) is Annotated:
            tp = typing.get_args(tp)[0]
            continue
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp


def _fields(tp: Any) -> dict[str, Any] | None:
    """Field name -> type of a model, dataclass or TypedDict; None for anything else."""
    tp = _strip(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return {name: f.annotation for name, f in tp.model_fields.items()}
    if dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp, include_extras=True)
        return {f.name: hints[f.name] for f in dataclasses.fields(tp) if f.init}
    if isinstance(tp, type) and issubclass(tp, dict) and hasattr(tp, "__required_keys__"):
        return typing.get_type_hints(tp, include_extras=True)
    return None


def _type_at(root: Any, loc: Sequence[Any]) -> Any:
    """The declared type at ``loc`` under ``root`` (None when it cannot be followed)."""
    tp = root
    for part in loc:
        fields = _fields(tp)
        if fields is not None:
            if part not in fields:
                return None
            tp = fields[part]
            continue
        base = _strip(tp)
        origin = typing.get_origin(base)
        if origin in (dict, Mapping):
            tp = typing.get_args(base)[1]
        elif origin in (tuple, list):
            tp = typing.get_args(base)[0]
        else:
            return None
    return tp


def error_line(exc: ValidationError, root: Any = None, prefix: str = "") -> str:
    """The first problem of ``exc`` as one line: ``key: got value; what is accepted``."""
    errors = exc.errors(include_url=False)
    err = min(errors, key=lambda e: len(e["loc"]))  # the outermost problem first
    loc = tuple(err["loc"])
    kind = err["type"]
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        fields = _fields(_type_at(root, loc[:-1])) if root is not None else None
        where = dotted(loc[:-1], prefix)
        accepted = f"; accepted keys: {', '.join(fields)}" if fields else ""
        return f"{dotted(loc, prefix)}: unknown key {loc[-1]!r} in {where}{accepted}{more}"
    if kind == "missing" or kind == "missing_argument":
        return f"{dotted(loc, prefix)}: missing required key{more}"
    value = err.get("input")
    raised = err.get("ctx", {}).get("error")
    if isinstance(raised, KeyProblem):
        return f"{dotted((*loc, raised.key), prefix)}: {raised}{more}"
    if isinstance(raised, Invalid):
        problem = str(raised)
    elif kind in ("dict_type", "model_type", "model_attributes_type", "dataclass_type"):
        problem = "must be a mapping"
    elif kind in ("list_type", "tuple_type"):
        problem = "must be a list"
    elif kind == "too_short":
        problem = "must not be empty"
    else:
        problem = err["msg"][0].lower() + err["msg"][1:]
    return f"{dotted(loc, prefix)}: got {shown(value)}; {problem}{more}"


@functools.cache
def adapter(tp: Any) -> TypeAdapter:
    """The (cached) pydantic adapter of a declared type."""
    return TypeAdapter(tp)


def validate(tp: Any, value: Any, error: Callable[[str], E] = ValueError, prefix: str = "") -> Any:
    """``value`` validated against the declared type ``tp``; ``error(one line)`` raised if not."""
    try:
        return adapter(tp).validate_python(value)
    except ValidationError as exc:
        raise error(error_line(exc, tp, prefix)) from None


def json_schema(tp: Any, title: str | None = None) -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a declared type, for editors to check a YAML file."""
    schema = adapter(tp).json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    if title is not None:
        schema["title"] = title
    return schema


# ------------------------------------------------------------------------------ dataclass arguments


def field_type(annotation: Any, rule: Mapping[str, Any] | None = None) -> Any:
    """The strict type of a dataclass field from its annotation and a rule (range, choices).

    ``float`` -> :func:`Number` (``lo``, ``hi``, ``lo_open``, ``hi_open``), ``int`` ->
    :func:`Integer` (``lo``, ``hi``), ``bool`` -> :data:`Flag`, ``str`` -> :func:`Choice` with
    ``choices`` or :data:`Text`; ``X | None`` accepts None; ``rule["path"]`` makes a path;
    ``rule["deferred"]`` makes the type :func:`Deferred` (declared here, checked by the class's
    own resolution of it); anything else is left to the class's own checks.
    """
    rule = dict(rule or {})
    if rule.pop("path", False):
        return OptionalPath
    if rule.pop("deferred", False):
        return Deferred(field_type(annotation, rule))
    if typing.get_origin(annotation) is Annotated:  # declared with a type of this module
        return annotation
    tp = annotation
    optional = False
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        optional = len(args) < len(typing.get_args(tp))
        if len(args) != 1:
            return Any
        tp = args[0]
    if tp is bool:
        return Flag if not optional else Annotated[bool | None, BeforeValidator(
            lambda v: v if v is None else _check_flag(v))]  # fmt: skip
    if tp is float:
        return Number(**rule, optional=optional)
    if tp is int:
        return Integer(**rule, optional=optional)
    if tp is str:
        if "choices" in rule:
            return Choice(rule["choices"], optional=optional)
        return Text if not optional else Annotated[str | None, BeforeValidator(
            lambda v: v if v is None else _check_text(v))]  # fmt: skip
    if typing.get_origin(tp) in (Mapping, dict) or tp in (Mapping, dict):
        if not optional:
            return AnyMapping
        return Annotated[dict[str, Any] | None, BeforeValidator(
            lambda v: v if v is None else _check_mapping(v))]  # fmt: skip
    if typing.get_origin(tp) is tuple and len(typing.get_args(tp)) == 2:
        item, dots = typing.get_args(tp)
        if dots is Ellipsis:
            return List(field_type(item, rule), scalar=True)
    return Any


def dataclass_fields(
    cls: type, rules: Mapping[str, Mapping[str, Any]] | None = None
) -> dict[str, tuple[Any, Any]]:
    """``name -> (strict type, default)`` of a dataclass's init fields, for ``create_model``."""
    rules = rules or {}
    hints = typing.get_type_hints(cls, include_extras=True)
    declared: dict[str, tuple[Any, Any]] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        rule = {**rules.get(f.name, {}), **f.metadata.get("schema", {})}
        if f.default is not dataclasses.MISSING:
            default: Any = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = Field(default_factory=f.default_factory)
        else:
            default = ...
        declared[f.name] = (field_type(hints[f.name], rule), default)
    return declared


@functools.cache
def _arguments_model(cls: type, rules_key: tuple) -> type[BaseModel]:
    rules = {name: dict(rule) for name, rule in rules_key}
    return create_model(
        f"{cls.__name__}Arguments", __config__=STRICT, **dataclass_fields(cls, rules)
    )


def arguments_model(cls: type, rules: Mapping[str, Mapping[str, Any]]) -> type[BaseModel]:
    """A pydantic model of a dataclass's init fields: types from the annotations, ranges and
    choices from ``rules`` (field name -> rule, see :func:`field_type`) or the field's
    ``metadata["schema"]``. A field added to the dataclass is checked by its type at once."""
    key = tuple(sorted((name, tuple(sorted(rule.items()))) for name, rule in rules.items()))
    return _arguments_model(cls, key)


def check_arguments_mapping(
    cls: type,
    values: Mapping[str, Any],
    error: Callable[[str], E] = ValueError,
    prefix: str = "",
    rules: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """A mapping of ``cls``'s init arguments validated by :func:`arguments_model` (unknown keys,
    types, ranges), returned with the checked values; ``error(one line)`` if not."""
    model = arguments_model(cls, rules or {})
    try:
        checked = model.model_validate(dict(values))
    except ValidationError as exc:
        raise error(error_line(exc, model, prefix)) from None
    return {name: getattr(checked, name) for name in values}


def check_arguments(
    obj: Any,
    rules: Mapping[str, Mapping[str, Any]] | None = None,
    error: Callable[[str], E] = ValueError,
    prefix: str = "",
) -> dict[str, Any]:
    """The init fields of dataclass instance ``obj`` validated by :func:`arguments_model`."""
    values = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}
    return check_arguments_mapping(type(obj), values, error, prefix, rules)


__all__ = [
    "MAX_SEED",
    "STRICT",
    "AnyMapping",
    "Choice",
    "Deferred",
    "ExactKeys",
    "Flag",
    "Inline",
    "Integer",
    "Invalid",
    "JsonSchemaExtra",
    "KeyProblem",
    "Kind",
    "List",
    "Name",
    "NonEmpty",
    "Number",
    "OptionalPath",
    "Pair",
    "Strict",
    "Text",
    "adapter",
    "arguments_model",
    "check_arguments",
    "check_arguments_mapping",
    "check_integer",
    "dataclass_fields",
    "dotted",
    "error_line",
    "field_type",
    "integer_requirement",
    "invalid",
    "json_schema",
    "one_of",
    "shown",
    "validate",
]
