"""The one typed-TOML loader: a dataclass's type hints drive the parsing of a TOML table.

    raw = read_toml("configs/train_cpu.toml", ConfigError, "config file")     # dict, or error naming the file
    cfg = from_table(OptimConfig, raw["optim"], "train.toml: [optim]", ConfigError, base=OptimConfig())
    text = to_toml({"recipe": "cpu", "optim": cfg})                            # writes what from_table reads

Rules, the same for every file the project reads (training configs, robot configs, calibrations):
- a key the dataclass does not have is an error naming the key, the allowed keys and the closest one;
- a value of the wrong type is an error naming `where.key`, the type expected and the value given;
  types: bool, int (64-bit), float (finite; an integer is accepted), str, pathlib.Path, `T | None`,
  `tuple[T, ...]`, `tuple[A, B]`, `list[T]`, `dict[str, T]`, `Literal[...]` and nested dataclasses;
- ranges and choices are field metadata, checked after the type: `field(default=..., metadata=
  {"ge": 0, "le": 1, "gt": ..., "lt": ..., "choices": (...)})`;
- a field without a default must be given; every default is stated once, in the dataclass;
- a field with metadata {"internal": True} (say, the file a config came from) is not read from files.
Every error is `error(message)` for the caller's error class (a ValueError subclass); messages start
with `where`, which names the file (and section) as the caller wants it shown.
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import types
import typing
from pathlib import Path
from typing import Any

from dataio.errors import read_text_utf8


def read_toml(path: str | Path, error: type[Exception], what: str = "file") -> dict:
    """The file parsed as TOML; a missing, unreadable, non-UTF-8 or malformed file raises `error` naming it."""
    import tomllib

    path = Path(path)
    try:
        return tomllib.loads(read_text_utf8(path, error, what))
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML ({e})") from None


def closest(key: str, allowed) -> str:
    """' (did you mean 'x'?)' for the allowed key nearest to a misspelt one, else ''."""
    near = difflib.get_close_matches(key, list(allowed), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def check_keys(table: dict, allowed, where: str, error: type[Exception], what: str = "keys") -> None:
    """`error` for the first key of `table` not in `allowed`, naming the allowed ones."""
    for key in table:
        if key not in allowed:
            raise error(f"{where.removesuffix(':')}: unknown key {key!r}; allowed {what}: {list(allowed)}"
                        f"{closest(str(key), allowed)}")


def key_where(where: str, key: str) -> str:
    """'file: [optim]' + 'lr' → 'file: [optim].lr'; a file's top level, 'file:' + 'lr' → 'file: lr'."""
    return f"{where} {key}" if where.endswith(":") else f"{where}.{key}"


_NAMES = {bool: "true/false", int: "an integer", float: "a number", str: "a string", Path: "a path (string)"}


def type_name(typ) -> str:
    """How an expected type reads in an error message."""
    if typ in _NAMES:
        return _NAMES[typ]
    origin, args = typing.get_origin(typ), typing.get_args(typ)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(type_name(a) for a in args if a is not type(None)) + " (or omitted)"
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (tuple, list):
        return f"a list of {type_name(args[0]).removeprefix('a ').removeprefix('an ')}s" if args else "a list"
    if origin is dict or dataclasses.is_dataclass(typ):
        return "a table"
    return getattr(typ, "__name__", str(typ))


def coerce(value: Any, typ, where: str, error: type[Exception]) -> Any:
    """Check/convert one TOML value to `typ` (module docstring); `error` names `where` otherwise."""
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
        raise error(f"{where}: expected {type_name(typ).removesuffix(' (or omitted)')}, got {value!r}")
    if typ is bool:
        if not isinstance(value, bool):
            raise error(f"{where}: expected true/false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise error(f"{where}: expected an integer, got {value!r}")
        if not -2**63 <= value < 2**63:
            raise error(f"{where}: {value} is out of range; allowed: a 64-bit integer")
        return int(value)
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise error(f"{where}: expected a number, got {value!r}")
        if not -1e300 < value < 1e300:  # NaN, inf and integers too large for a float
            raise error(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if typ in (str, Path):
        if not isinstance(value, str):
            raise error(f"{where}: expected {_NAMES[typ]}, got {value!r}")
        return typ(value)
    if origin is typing.Literal:
        if value not in args or isinstance(value, bool):
            raise error(f"{where}: {value!r} is not allowed; allowed: {', '.join(map(str, args))}")
        return value
    if origin in (tuple, list):
        if hasattr(value, "__array__") and not isinstance(value, (str, bytes)):
            value = list(value)  # a numpy array given in code (TOML gives lists)
        if not isinstance(value, (list, tuple)):
            raise error(f"{where}: expected {type_name(typ)}, got {value!r}")
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise error(f"{where}: expected {len(args)} values, got {len(value)}: {value!r}")
            return tuple(coerce(v, a, f"{where}[{i}]", error) for i, (v, a) in enumerate(zip(value, args)))
        items = [coerce(v, args[0], f"{where}[{i}]", error) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise error(f"{where}: expected a table, got {value!r}")
        return {str(k): coerce(v, args[1], f"{where}.{k}", error) for k, v in value.items()}
    if dataclasses.is_dataclass(typ):
        return from_table(typ, value, where if where.endswith(":") else f"{where}", error)
    raise error(f"{where}: unsupported field type {typ}")  # pragma: no cover


def check_range(value: Any, meta: typing.Mapping, where: str, error: type[Exception]) -> None:
    """The field metadata's ge / gt / le / lt / choices, checked on a value of the right type."""
    if value is None:
        return
    if "choices" in meta and value not in meta["choices"]:
        raise error(f"{where}: {value!r} is not allowed; allowed: {', '.join(map(str, meta['choices']))}")
    for key, ok, word in (("ge", lambda v, b: v >= b, ">="), ("gt", lambda v, b: v > b, ">"),
                          ("le", lambda v, b: v <= b, "<="), ("lt", lambda v, b: v < b, "<")):
        if key in meta:
            values = value if isinstance(value, (tuple, list)) else (value,)
            if not all(ok(v, meta[key]) for v in values):
                raise error(f"{where}: {value!r} is out of range; allowed: {word} {meta[key]}")


def from_table(cls, table: Any, where: str, error: type[Exception], base: Any = None):
    """A `cls` instance from one TOML table: `base`'s values (or the field defaults) overlaid with the
    table's; unknown keys, wrong types, ranges and missing required fields are `error`s naming `where`."""
    if not isinstance(table, dict):
        raise error(f"{where.removesuffix(':')}: expected a table of keys, got {table!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and not f.metadata.get("internal")}
    check_keys(table, list(fields), where, error)
    values = {}
    for name, f in fields.items():
        at = key_where(where, name)
        if name in table:
            values[name] = coerce(table[name], hints[name], at, error)
            check_range(values[name], f.metadata, at, error)
        elif base is None and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise error(f"{where.removesuffix(':')}: missing key {name!r} ({type_name(hints[name])})")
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
