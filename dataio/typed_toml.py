"""The one typed-TOML loader: a dataclass's type hints drive the parsing of a TOML table.

    raw = read_toml("configs/train_cpu.toml", ConfigError, "config file")     # dict, or error naming the file
    cfg = from_table(OptimConfig, raw["optim"], "train.toml: [optim]", ConfigError, base=OptimConfig())
    text = to_toml({"recipe": "cpu", "optim": cfg})                            # writes what from_table reads

Rules, the same for every file the project reads (training, robot and render configs, calibrations,
scenario and sweep files):
- a key the dataclass does not have is an error naming the key, the allowed keys and the closest one;
- a value of the wrong type is an error naming `where.key`, the type expected and the value given;
  types: bool, int (64-bit), float (finite; an integer is accepted), str, pathlib.Path, `T | None`,
  `tuple[T, ...]`, `tuple[A, B]`, `list[T]`, `dict[str, T]`, `Literal[...]` and nested dataclasses;
- ranges and choices are field metadata, checked after the type: `field(default=..., metadata=
  {"ge": 0, "le": 1, "gt": ..., "lt": ..., "unit": " m", "choices": (...)})`;
- a field without a default must be given; every default is stated once, in the dataclass;
- a field with metadata {"internal": True} (say, the file a config came from) is not read from files;
  {"key": "shape"} reads the field from a file key of another name;
- a type that parses itself is `Annotated[T, parser]`: `parser.parse(value, T, where, error)` returns
  the field's value (a knob that is a number or a range, say); it may return `Fields(a=..., b=...)` to
  set several fields from one key, and `parser.describe(T)` says what it accepts. `OneOrMany()` (a value
  or a list of them) and `NonEmpty(what)` (a list with at least one item) are two such parsers.
Errors: `where` is a string naming the file (and section) as the caller wants it shown, and each
error is `error(f"{where}: {message}")` for the caller's error class (a ValueError subclass); or
`where` is an `Origin` (a file, a dotted key, and which file of an `extends` chain set each key:
provenance) and each error is `error(file, key, message)` of a `FileKeyError` subclass, naming the
file that set the key.
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dataio.errors import read_text_utf8


class FileKeyError(ValueError):
    """An error located by file and dotted key (None: the file as a whole). `file`, `key` and `message`
    say where and what; str() is `FILE: KEY: MESSAGE`. Raised for tables read with an `Origin`."""

    def __init__(self, file: str | Path, key: str | None, message: str) -> None:
        self.file, self.key, self.message = str(file), key, message
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


@dataclasses.dataclass(frozen=True)
class Origin:
    """Where a value sits: `file`, the dotted `key` in it ("" for the top level), and `provenance`
    (dotted key -> the file that set it, for tables merged from an `extends` chain)."""

    file: Path
    key: str = ""
    provenance: Mapping[str, Path] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def at(self, name: str) -> Origin:
        return dataclasses.replace(self, key=f"{self.key}.{name}" if self.key else str(name))

    def item(self, index: int) -> Origin:
        return dataclasses.replace(self, key=f"{self.key}[{index}]")

    def source(self) -> Path:
        """The file that set `key` (or the table holding it); `file` where no provenance says."""
        k = self.key
        while k:
            if k in self.provenance:
                return Path(self.provenance[k])
            cut = max(k.rfind("."), k.rfind("["))
            k = k[:cut] if cut > 0 else ""
        return Path(self.file)


Where = typing.Union[str, Origin]


def fail(where: Where, error: type[Exception], message: str) -> Exception:
    """The `error` to raise for `message` at `where` (module docstring: a string or an Origin)."""
    if isinstance(where, Origin):
        return error(where.source(), where.key or None, message)
    return error(f"{where.removesuffix(':')}: {message}")


def read_toml(path: str | Path, error: type[Exception], what: str = "file") -> dict:
    """The file parsed as TOML; a missing, unreadable, non-UTF-8 or malformed file raises `error` naming
    it (as `error(file, None, message)` for a FileKeyError)."""
    import tomllib

    path = Path(path)
    located = isinstance(error, type) and issubclass(error, FileKeyError)

    class _Unreadable(ValueError):
        pass

    try:
        return tomllib.loads(read_text_utf8(path, _Unreadable if located else error, what))
    except _Unreadable as e:
        raise error(path, None, str(e).removeprefix(f"{path}: ")) from None
    except tomllib.TOMLDecodeError as e:  # the message carries "(at line L, column C)"
        raise fail(Origin(path) if located else str(path), error, f"not valid TOML ({e})") from None


def closest(key: str, allowed) -> str:
    """' (did you mean 'x'?)' for the allowed key nearest to a misspelt one, else ''."""
    near = difflib.get_close_matches(key, [str(a) for a in allowed], n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def check_keys(table: dict, allowed, where: Where, error: type[Exception], what: str = "keys") -> None:
    """`error` for the first key of `table` not in `allowed`, naming the allowed ones."""
    for key in table:
        if key not in allowed:
            at = where.at(key) if isinstance(where, Origin) else where
            raise fail(at, error, f"unknown key {key!r}; allowed {what}: {list(allowed)}{closest(str(key), allowed)}")


def key_where(where: Where, key: str) -> Where:
    """'file: [optim]' + 'lr' → 'file: [optim].lr'; a file's top level, 'file:' + 'lr' → 'file: lr'."""
    if isinstance(where, Origin):
        return where.at(key)
    return f"{where} {key}" if where.endswith(":") else f"{where}.{key}"


def item_where(where: Where, index: int) -> Where:
    """'file: colour' + 1 → 'file: colour[1]'."""
    return where.item(index) if isinstance(where, Origin) else f"{where}[{index}]"


_KINDS = {bool: "boolean", int: "integer", float: "number", str: "string", list: "list", dict: "table"}


def show(value: Any) -> str:
    """A value as an error message quotes it, with its TOML kind: `'50' (string)`."""
    kind = _KINDS.get(type(value))
    return f"{value!r} ({kind})" if kind else repr(value)


def options(allowed) -> str:
    """Allowed values as a message lists them: strings quoted, `'none', 'zmq'`."""
    return ", ".join(repr(a) if isinstance(a, str) else str(a) for a in allowed)


def _not_allowed(value: Any, allowed, where: Where, error: type[Exception]) -> Exception:
    hint = closest(value, allowed) if isinstance(value, str) else ""
    return fail(where, error, f"{value!r} is not allowed; allowed: {options(allowed)}{hint}")


_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string", Path: "a path (string)"}


def _parser(typ) -> tuple[Any, Any]:
    """(base type, parser) of `Annotated[T, parser]`; (typ, None) otherwise."""
    if typing.get_origin(typ) is typing.Annotated:
        base, *extras = typing.get_args(typ)
        return base, next((x for x in extras if hasattr(x, "parse")), None)
    return typ, None


def type_name(typ) -> str:
    """How an expected type reads in an error message."""
    typ, parser = _parser(typ)
    if parser is not None and hasattr(parser, "describe"):
        return parser.describe(typ)
    if typ in _NAMES:
        return _NAMES[typ]
    origin, args = typing.get_origin(typ), typing.get_args(typ)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_name(a) for a in args if a is not type(None)) + " (or omitted)"
    if origin is typing.Literal:
        return "one of " + options(args)
    if origin in (tuple, list):
        return f"a list of {type_name(args[0]).removeprefix('a ').removeprefix('an ')}s" if args else "a list"
    if origin is dict or dataclasses.is_dataclass(typ):
        return "a table"
    return getattr(typ, "__name__", str(typ))


class Fields(dict):
    """What a parser returns to set several fields of its table from one key: Fields(mode=..., range=...)."""


@dataclasses.dataclass(frozen=True)
class OneOrMany:
    """Parser of `tuple[T, ...]` written as one value or a list of them (`shape = "box"` or
    `shape = ["box", "sphere"]`); an empty list is an error."""

    def describe(self, typ) -> str:
        return f"{type_name(typing.get_args(typ)[0])} or a list of them"

    def parse(self, value: Any, typ, where: Where, error: type[Exception]) -> tuple:
        item = typing.get_args(typ)[0]
        if not isinstance(value, list):
            return (coerce(value, item, where, error),)
        if not value:
            raise fail(where, error, f"expected {self.describe(typ)}, got an empty list")
        return tuple(coerce(v, item, item_where(where, j), error) for j, v in enumerate(value))


@dataclasses.dataclass(frozen=True)
class NonEmpty:
    """Parser of a list type that must hold at least one item (`what`: how its items read)."""

    what: str

    def describe(self, typ) -> str:
        return f"a non-empty list of {self.what}"

    def parse(self, value: Any, typ, where: Where, error: type[Exception]) -> Any:
        if not isinstance(value, list) or not value:
            raise fail(where, error, f"expected {self.describe(typ)}, got {show(value)}")
        return coerce(value, typ, where, error)


def coerce(value: Any, typ, where: Where, error: type[Exception]) -> Any:
    """Check/convert one TOML value to `typ` (module docstring); `error` names `where` otherwise."""
    typ, parser = _parser(typ)
    if parser is not None:
        return parser.parse(value, typ, where, error)
    origin, args = typing.get_origin(typ), typing.get_args(typ)
    if typ is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return coerce(value, inner[0], where, error)
        for a in inner:
            try:
                return coerce(value, a, where, error)
            except error:
                continue
        raise fail(where, error, f"expected {type_name(typ).removesuffix(' (or omitted)')}, got {show(value)}")
    if typ is bool:
        if not isinstance(value, bool):
            raise fail(where, error, f"expected true or false, got {show(value)}")
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise fail(where, error, f"expected an integer, got {show(value)}")
        if not -2**63 <= value < 2**63:
            raise fail(where, error, f"{value} is out of range; allowed: a 64-bit integer")
        return int(value)
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise fail(where, error, f"expected a number, got {show(value)}")
        if not -1e300 < value < 1e300:  # NaN, inf and integers too large for a float
            raise fail(where, error, f"expected a finite number, got {show(value)}")
        return float(value)
    if typ in (str, Path):
        if not isinstance(value, str):
            raise fail(where, error, f"expected {_NAMES[typ]}, got {show(value)}")
        return typ(value)
    if origin is typing.Literal:
        if value not in args or isinstance(value, bool):
            raise _not_allowed(value, args, where, error)
        return value
    if origin in (tuple, list):
        if hasattr(value, "__array__") and not isinstance(value, (str, bytes)):
            value = list(value)  # a numpy array given in code (TOML gives lists)
        if not isinstance(value, (list, tuple)):
            raise fail(where, error, f"expected {type_name(typ)}, got {show(value)}")
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise fail(where, error, f"expected {len(args)} values, got {len(value)} values: {value!r}")
            return tuple(coerce(v, a, item_where(where, i), error) for i, (v, a) in enumerate(zip(value, args)))
        items = [coerce(v, args[0], item_where(where, i), error) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise fail(where, error, f"expected a table, got {show(value)}")
        return {str(k): coerce(v, args[1], key_where(where, str(k)), error) for k, v in value.items()}
    if dataclasses.is_dataclass(typ):
        return from_table(typ, value, where, error)
    raise fail(where, error, f"unsupported field type {typ}")  # pragma: no cover


def check_range(value: Any, meta: typing.Mapping, where: Where, error: type[Exception]) -> None:
    """The field metadata's ge / gt / le / lt (with "unit") and choices, checked on a value of the right type."""
    if value is None:
        return
    if "choices" in meta and value not in meta["choices"]:
        raise _not_allowed(value, meta["choices"], where, error)
    values = value if isinstance(value, (tuple, list)) else (value,)
    unit = meta.get("unit", "")
    if "ge" in meta and "le" in meta:
        if not all(meta["ge"] <= v <= meta["le"] for v in values):  # NaN is out of every range
            raise fail(where, error, f"{value!r} is out of range; allowed: {meta['ge']}..{meta['le']}{unit}")
    for key, ok, word in (("ge", lambda v, b: v >= b, ">="), ("gt", lambda v, b: v > b, ">"),
                          ("le", lambda v, b: v <= b, "<="), ("lt", lambda v, b: v < b, "<")):
        if key in meta and not all(ok(v, meta[key]) for v in values):
            raise fail(where, error, f"{value!r} is out of range; allowed: {word} {meta[key]}{unit}")


def file_key(f: dataclasses.Field) -> str:
    """The key a file writes field `f` under: its name, or its metadata's "key"."""
    return f.metadata.get("key", f.name)


def table_keys(cls) -> tuple[str, ...]:
    """The keys a file may write in a table of `cls`, in field order."""
    return tuple(file_key(f) for f in dataclasses.fields(cls) if f.init and not f.metadata.get("internal"))


def from_table(cls, table: Any, where: Where, error: type[Exception], base: Any = None,
               given: Mapping[str, Any] | None = None):
    """A `cls` instance from one TOML table: `base`'s values (or the field defaults) overlaid with the
    table's, and `given` values for internal fields; unknown keys, wrong types, ranges and missing required
    fields are `error`s naming `where`."""
    if not isinstance(table, dict):
        raise fail(where, error, f"expected a table of keys, got {show(table)}")
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = {file_key(f): f for f in dataclasses.fields(cls) if f.init and not f.metadata.get("internal")}
    check_keys(table, list(fields), where, error)
    values = dict(given or {})
    for key, f in fields.items():
        at = key_where(where, key)
        if key in table:
            value = coerce(table[key], hints[f.name], at, error)
            if isinstance(value, Fields):
                values.update(value)
                continue
            check_range(value, f.metadata, at, error)
            values[f.name] = value
        elif base is None and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            if isinstance(where, Origin):
                raise fail(at, error, f"required key is missing ({type_name(hints[f.name])})")
            raise fail(where, error, f"missing key {key!r} ({type_name(hints[f.name])})")
    return dataclasses.replace(base, **values) if base is not None else cls(**values)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isfinite(v):
            return repr(v)
        raise ValueError(f"cannot write non-finite float {v} to TOML")
    if isinstance(v, (str, Path)):
        return json.dumps(str(v))  # a JSON string is a valid TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise ValueError(f"cannot write {type(v).__name__} to TOML")


def to_toml(doc: dict) -> str:
    """TOML text of {key: value or dataclass}: plain values first, then one [section] per dataclass
    (None values are left out, as TOML has no null)."""
    plain = [f"{k} = {_value(v)}" for k, v in doc.items() if v is not None and not dataclasses.is_dataclass(v)]
    lines = list(plain)
    for name, section in doc.items():
        if dataclasses.is_dataclass(section):
            lines += ["", f"[{name}]"]
            lines += [f"{f.name} = {_value(getattr(section, f.name))}" for f in dataclasses.fields(section)
                      if getattr(section, f.name) is not None]
    return "\n".join(lines) + "\n"
