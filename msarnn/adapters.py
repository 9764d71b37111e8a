"""A policy kind for policies built outside this project (studies.policies): the adapter point for
vision-language-action models such as π0 and SmolVLA.

    register_adapter("pi0", loader)      # loader(path: Path) -> policy with reset() / step(obs) -> PolicyAction
    # a folder holding adapter.json = {"kind": "pi0", "task": "take_kettle", ...} is then a policy reference

π0 (3.5 B parameters) and SmolVLA (0.45 B) need pretrained vision-language weights fetched from a
model hub, which this project's machines cannot download, so they are not built here; the kinds
"pi0" and "smolvla" are registered with a loader that says so. A user with the weights writes a
loader that builds the model, maps robot_hal.interface.Observation (two 128×256 RGB images, the 13-D
motor vector) to its inputs and its action chunk to a 13-D world-frame target [rad, m] (executing the
first action each step, as the paper does), calls register_adapter(name, loader) before `msarnn eval`
/ `sweep` run, and names the adapter folder in a sweep like any checkpoint. The policy gets the same
safety layer and servo as every other one.

The three functions of a policy kind:
    claims(path)            the folder holds adapter.json
    load(path, threads)     the registered loader of adapter.json's "kind"
    trained_task(path)      adapter.json's "task" (None when absent), after checking its kind is registered
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

ADAPTER_FILE = "adapter.json"
Loader = Callable[[Path], object]


class AdapterError(ValueError):
    """adapter.json is unreadable or names a kind nobody registered."""


def _needs_pretrained_weights(kind: str) -> Loader:
    def loader(path: Path):
        raise NotImplementedError(
            f"{path}: a {kind} policy needs pretrained vision-language weights that cannot be fetched on this machine; "
            f"register a loader with msarnn.adapters.register_adapter({kind!r}, loader) (see msarnn/adapters.py)")
    return loader


LOADERS: dict[str, Loader] = {"pi0": _needs_pretrained_weights("pi0"),
                              "smolvla": _needs_pretrained_weights("smolvla")}


def register_adapter(kind: str, loader: Loader) -> None:
    """Serve adapter folders whose adapter.json says {"kind": kind} with `loader` (replaces an earlier one)."""
    LOADERS[kind] = loader


def _meta(path: Path) -> dict:
    f = Path(path) / ADAPTER_FILE
    try:
        meta = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise AdapterError(f"{f}: unreadable adapter description ({e})") from None
    if not isinstance(meta, dict) or meta.get("kind") not in LOADERS:
        raise AdapterError(f"{f}: 'kind' must be one of the registered adapters {sorted(LOADERS)}, got "
                           f"{meta.get('kind') if isinstance(meta, dict) else meta!r}")
    return meta


def claims(path: Path) -> bool:
    return (Path(path) / ADAPTER_FILE).is_file()


def load(path: Path, threads: int | None = 1):
    return LOADERS[_meta(path)["kind"]](Path(path))


def trained_task(path: Path) -> str | None:
    return _meta(path).get("task")
