"""Seeded mutations of valid inputs, for the parser fuzz tests (tests/test_fuzz_parsers.py).

    for tree in tree_mutations(valid_dict, rng, n):    # wrong types, huge values, NaN/inf, missing/unknown keys
    for data in byte_mutations(valid_bytes, rng, n):   # truncation, bit flips, junk inserted
    failures = fuzz(parse, inputs, allowed=(ScenarioError,), budget_s=4.0)

`fuzz` runs `parse` on every input until the time budget is spent and returns the inputs that raised
anything but an allowed error (or an allowed error whose message is empty or more than one line).
"""
from __future__ import annotations

import copy
import json
import math
import time
from typing import Any, Callable, Iterable, Iterator

import numpy as np

BAD_VALUES: tuple[Any, ...] = (
    "x", "", "nan", [], [1, 2, 3], [[1], "a"], {}, {"zz": 1}, True, False, 0, -1, 1, 7, 2**31, 2**63, 10**30, -10**30,
    0.5, -0.5, 1e-300, 1e308, -1e308, math.nan, math.inf, -math.inf,
)


def _paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys / list indices) to a node of `tree`, the root excluded."""
    out = []
    if isinstance(tree, dict):
        items = tree.items()
    elif isinstance(tree, list):
        items = enumerate(tree)
    else:
        return out
    for k, v in items:
        out.append(prefix + (k,))
        out.extend(_paths(v, prefix + (k,)))
    return out


def _get(tree, path):
    for k in path:
        tree = tree[k]
    return tree


def mutate_tree(tree: Any, rng: np.random.Generator, json_null: bool = False) -> Any:
    """One to three random edits of a deep copy of `tree`: replace a node by a bad value, delete it,
    add an unknown key beside it, or duplicate it into a list."""
    tree = copy.deepcopy(tree)
    values = BAD_VALUES + ((None,) if json_null else ())
    for _ in range(int(rng.integers(1, 4))):
        paths = _paths(tree)
        if not paths:
            return tree
        path = paths[int(rng.integers(len(paths)))]
        parent, key = _get(tree, path[:-1]), path[-1]
        op = int(rng.integers(4))
        if op == 0 or op == 3:
            parent[key] = copy.deepcopy(values[int(rng.integers(len(values)))])
        elif op == 1:
            del parent[key]
        elif op == 2 and isinstance(parent, dict):
            parent[f"unknown_{int(rng.integers(100))}"] = 1
        else:
            parent[key] = [copy.deepcopy(parent[key])]
    return tree


def tree_mutations(tree: Any, rng: np.random.Generator, n: int, json_null: bool = False) -> Iterator[Any]:
    for _ in range(n):
        yield mutate_tree(tree, rng, json_null)


def mutate_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    """Truncation, bit flips or inserted junk (one of them, at random places)."""
    b = bytearray(data)
    op = int(rng.integers(3))
    if op == 0 or len(b) < 2:
        return bytes(b[: int(rng.integers(0, max(1, len(b))))])
    if op == 1:
        for _ in range(int(rng.integers(1, 9))):
            i = int(rng.integers(len(b)))
            b[i] ^= 1 << int(rng.integers(8))
        return bytes(b)
    i = int(rng.integers(len(b)))
    return bytes(b[:i]) + bytes(rng.integers(0, 256, int(rng.integers(1, 16)), dtype=np.uint8)) + bytes(b[i:])


def byte_mutations(data: bytes, rng: np.random.Generator, n: int) -> Iterator[bytes]:
    for _ in range(n):
        yield mutate_bytes(data, rng)


def fuzz(parse: Callable[[Any], Any], inputs: Iterable[Any], allowed: tuple[type[BaseException], ...],
         budget_s: float) -> tuple[int, int, list[str]]:
    """(inputs tried, inputs rejected, failures): a failure is an exception outside `allowed`, or an
    allowed one whose message is empty or spans lines."""
    t0, tried, rejected, failures = time.monotonic(), 0, 0, []
    for x in inputs:
        if time.monotonic() - t0 > budget_s:
            break
        tried += 1
        try:
            parse(x)
        except allowed as e:
            rejected += 1
            msg = str(e)
            if not msg.strip() or "\n" in msg.strip():
                failures.append(f"{type(e).__name__} with a message that is not one line: {msg!r} for {_show(x)}")
        except Exception as e:  # noqa: BLE001 - exactly what the fuzz test looks for
            failures.append(f"{type(e).__name__}: {e} for {_show(x)}")
    return tried, rejected, failures


def _show(x: Any) -> str:
    s = repr(x) if isinstance(x, (bytes, bytearray)) else json.dumps(x, default=str)
    return s if len(s) < 300 else s[:300] + "..."


# -------------------------------------------------------------------------------------- TOML out
def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dump_toml(tree: dict) -> str:
    """A TOML document of `tree`: top-level scalars and arrays, then one [table] per top-level
    table (nested tables and arrays of tables inline)."""
    head = [f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in tree.items() if not isinstance(v, dict)]
    body = []
    for k, v in tree.items():
        if isinstance(v, dict):
            body.append(f"\n[{json.dumps(str(k))}]")
            body += [f"{json.dumps(str(kk))} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(head + body) + "\n"
