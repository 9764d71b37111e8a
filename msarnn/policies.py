"""Which online policy serves a policy folder: a small registry, so the runner never names a model class.

    policy = load_policy("checkpoints/take_kettle/act")      # ACTPolicy; msa/sa/mono → MSARNNPolicy; dp → DiffusionPolicy
    task = policy_task("checkpoints/take_kettle/dp")         # the task it was trained on (None: unknown); checks it loads
    register_policy("my_vla", my_loader)                     # an adapter: my_loader(path: Path) -> Policy

A policy folder is either
  * a checkpoint (msarnn.checkpoint: checkpoint.json + model.safetensors); its `variant` picks the
    loader: msa | sa | mono → msarnn.policy.MSARNNPolicy, act | act_ap → msarnn.baselines.policy.ACTPolicy,
    dp → msarnn.baselines.policy.DiffusionPolicy; or
  * an adapter folder holding `adapter.json` = {"kind": NAME, "task": TASK, ...}: the loader registered
    for NAME is called with the folder and returns any object with the robot_hal.loop.Policy contract
    (reset(); step(obs) → PolicyAction with a (13,) target in the world frame [rad, m]).

The adapter point for vision-language-action models (π0, SmolVLA): they need pretrained
vision-language weights (billions of parameters, fetched from a model hub) that this project's
machines cannot download, so they are not built here. The kinds "pi0" and "smolvla" are registered
with a loader that says so. A user with the weights writes a loader that builds the model, maps
robot_hal.interface.Observation (two 128×256 RGB images, the 13-D motor vector) to its inputs and
its action chunk to a 13-D target (executing the first action each step, as the paper does), and
calls register_policy("pi0", loader) before `msarnn eval` / `sweep` run; a sweep then names the
adapter folder like any checkpoint.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

Loader = Callable[[Path], object]
ADAPTER_FILE = "adapter.json"


def _msarnn(path: Path):
    from msarnn.policy import MSARNNPolicy

    return MSARNNPolicy.from_checkpoint(path, device="cpu", threads=1)


def _act(path: Path):
    from msarnn.baselines.policy import ACTPolicy

    return ACTPolicy.from_checkpoint(path, device="cpu", threads=1)


def _dp(path: Path):
    from msarnn.baselines.policy import DiffusionPolicy

    return DiffusionPolicy.from_checkpoint(path, device="cpu", threads=1)


def _needs_pretrained_weights(kind: str) -> Loader:
    def loader(path: Path):
        raise NotImplementedError(
            f"{path}: a {kind} policy needs pretrained vision-language weights that cannot be fetched on this machine; "
            f"register a loader with msarnn.policies.register_policy({kind!r}, loader) (see msarnn/policies.py)")
    return loader


CHECKPOINT_LOADERS: dict[str, Loader] = {"msa": _msarnn, "sa": _msarnn, "mono": _msarnn,
                                         "act": _act, "act_ap": _act, "dp": _dp}
ADAPTER_LOADERS: dict[str, Loader] = {"pi0": _needs_pretrained_weights("pi0"),
                                      "smolvla": _needs_pretrained_weights("smolvla")}


def register_policy(kind: str, loader: Loader) -> None:
    """Serve adapter folders whose adapter.json says {"kind": kind} with `loader` (replaces an earlier one)."""
    ADAPTER_LOADERS[kind] = loader


def _adapter(path: Path) -> dict | None:
    f = path / ADAPTER_FILE
    if not f.is_file():
        return None
    meta = json.loads(f.read_text(encoding="utf-8"))
    if not isinstance(meta, dict) or meta.get("kind") not in ADAPTER_LOADERS:
        raise ValueError(f"{f}: 'kind' must be one of the registered adapters {sorted(ADAPTER_LOADERS)}, got "
                         f"{meta.get('kind') if isinstance(meta, dict) else meta!r}")
    return meta


def load_policy(path: str | Path):
    """A policy folder → a ready online policy (one CPU thread for the built-in ones)."""
    path = Path(path)
    meta = _adapter(path)
    if meta is not None:
        return ADAPTER_LOADERS[meta["kind"]](path)
    from msarnn.checkpoint import read_meta, resolve_checkpoint_dir

    d = resolve_checkpoint_dir(path)
    variant = read_meta(d)[0]["variant"]
    return CHECKPOINT_LOADERS[variant](d)


def policy_task(path: str | Path) -> str | None:
    """The task a policy folder was trained on (None: unknown), after checking that it loads: a
    checkpoint's description and weights must fit its model (msarnn.checkpoint.CheckpointError)."""
    path = Path(path)
    meta = _adapter(path)
    if meta is not None:
        return meta.get("task")
    from msarnn.checkpoint import load_checkpoint

    ckpt = load_checkpoint(path)
    ckpt.build_model()
    return ckpt.meta.get("task") or (ckpt.meta.get("data") or {}).get("task")
