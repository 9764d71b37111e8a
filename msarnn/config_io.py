"""Serialization of the training configuration (msarnn.config): plain dicts, TOML text and files, and back.

    save_config_toml(cfg, run_dir / "config.toml")     # the resolved config, loadable again
    cfg = train_config_from_dict(checkpoint_meta["train_config"], "checkpoint.json")   # validated
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from dataio import typed_toml
from dataio.atomic import atomic_write_text
from msarnn.config import SECTIONS, ConfigError, ModelConfig, TrainConfig, _update_section, apply_dict, validate


def config_to_dict(cfg) -> dict:
    """Nested plain dict (tuples become lists) of a TrainConfig or any section."""
    d = dataclasses.asdict(cfg)

    def fix(x):
        if isinstance(x, dict):
            return {k: fix(v) for k, v in x.items()}
        if isinstance(x, tuple):
            return [fix(v) for v in x]
        return x

    return fix(d)


def train_config_from_dict(d: dict, source: str = "<dict>") -> TrainConfig:
    return validate(apply_dict(TrainConfig(), d, source), source)


def model_config_from_dict(d: dict, source: str = "<dict>") -> ModelConfig:
    return _update_section(ModelConfig(), d, f"{source}: [model]")


def config_to_toml(cfg: TrainConfig) -> str:
    try:
        return typed_toml.to_toml({"recipe": cfg.recipe, **{name: getattr(cfg, name) for name in SECTIONS}})
    except ValueError as e:
        raise ConfigError(str(e)) from None


def save_config_toml(cfg: TrainConfig, path: str | Path) -> None:
    atomic_write_text(path, config_to_toml(cfg))
