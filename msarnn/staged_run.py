"""A staged run's bookkeeping (msarnn.train, docs/model.md "Staged training"): its stages.json, and
starting a run at stage 2 from a finished stage-1 checkpoint (`msarnn train --stage1 CKPT`).

    cfg = seed_config_from_stage1(asked_cfg, "checkpoints/take_kettle/msa")   # stage 1's config + the asked stage 2
    seed_run_from_stage1(cfg, ckpt, data_dir, run_dir, log)                   # the checkpoint as the run's step optim.steps
    StagesLog(run_dir).record(2, steps=..., wall_s=..., updates_this_session=..., val={...})
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from dataio.atomic import atomic_write_text
from msarnn import checkpoint as ckpt_io
from msarnn.config import ConfigError, TrainConfig, validate
from msarnn.config_io import train_config_from_dict
from msarnn.data import BASE, MotorNormalizer, dataset_task, load_episodes, model_motors, split_indices

STAGES_FILE = "stages.json"


class StagesLog:
    """run_dir/stages.json: per stage its updates, wall time of the session that finished it, s/update, validation."""

    def __init__(self, run_dir: Path) -> None:
        self.path = run_dir / STAGES_FILE

    def read(self) -> dict:
        try:
            return json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}

    def record(self, stage: int, steps: int, wall_s: float, updates_this_session: int, val: dict, **extra) -> None:
        d = self.read()
        d[f"stage{stage}"] = {"updates": steps, "updates_this_session": updates_this_session,
                              "wall_s_this_session": round(wall_s, 1),
                              "sec_per_update": round(wall_s / max(1, updates_this_session), 4),
                              "val": {k: round(float(v), 7) for k, v in val.items()}, **extra}
        atomic_write_text(self.path, json.dumps(d, indent=2))

    def note(self, key: str, value) -> None:
        d = self.read()
        d[key] = value
        atomic_write_text(self.path, json.dumps(d, indent=2))


def seed_config_from_stage1(cfg: TrainConfig, stage1: str | Path) -> TrainConfig:
    """The config of a run that starts at stage 2 from `stage1` (a checkpoint folder): the checkpoint's
    own training config (model, data, optim, run: what stage 1 was) with `cfg`'s stage2 section and
    `cfg`'s data.base_repr (stage 2 may learn the base as a velocity on a pose-trained stage 1)."""
    ck = ckpt_io.load_checkpoint(stage1)
    if ck.meta.get("variant") not in ("msa", "sa", "mono") or not ck.meta.get("train_config"):
        raise ckpt_io.CheckpointError(f"--stage1 {stage1}: not an MSARNN training checkpoint (variant "
                                      f"{ck.meta.get('variant')!r}, train_config {'present' if ck.meta.get('train_config') else 'missing'})")
    saved = train_config_from_dict(ck.meta["train_config"], str(ck.path))
    return validate(replace(saved, stage2=cfg.stage2, stage3=cfg.stage3, data=replace(saved.data, base_repr=cfg.data.base_repr), run=replace(saved.run, keep_checkpoints=cfg.run.keep_checkpoints,
                                                                   threads=cfg.run.threads, device=cfg.run.device)))


def seed_run_from_stage1(cfg: TrainConfig, stage1: str | Path, data_dir: str | Path, run_dir: Path, log,
                      other_data: bool = False) -> None:
    """Put the stage-1 checkpoint `stage1` into a fresh `run_dir` as its step-optim.steps checkpoint (no
    optimizer state: stage 2 has its own), after checking it is a finished stage 1 of this data
    (`other_data`: of this task, on other demonstrations — said in the log and in stages.json)."""
    if cfg.stage2.steps < 1:
        raise ConfigError("--stage1 needs [stage2] steps ≥ 1 (it starts a run at stage 2)")
    if ckpt_io.step_checkpoints(run_dir):
        raise ckpt_io.CheckpointError(f"{run_dir}: already holds checkpoints; --stage1 starts a fresh run folder "
                                      f"(resume it without --stage1)")
    ck = ckpt_io.load_checkpoint(stage1)
    if ck.step != cfg.optim.steps:
        raise ckpt_io.CheckpointError(f"--stage1 {ck.path}: step {ck.step}, but its config's optim.steps is "
                                      f"{cfg.optim.steps}: not a finished stage 1")
    data = load_episodes(data_dir, cfg.model.image_height, cfg.model.image_width)
    train_idx, val_idx = split_indices(len(data), cfg.data.val_fraction, cfg.run.seed)
    want = {"train_episodes": [data.names[i] for i in train_idx], "val_episodes": [data.names[i] for i in val_idx]}
    have = {k: ck.meta.get("data", {}).get(k) for k in want}
    if other_data:
        task = dataset_task(data_dir)
        if ck.meta.get("task") != task:
            raise ckpt_io.CheckpointError(f"--stage1 {ck.path}: a checkpoint of task {ck.meta.get('task')!r}, but "
                                          f"{data_dir} holds {task!r}; --stage1-other-data allows other "
                                          f"demonstrations of the same task only")
        log(f"stage 1 was trained on other demonstrations ({(ck.meta.get('data') or {}).get('dir')}); stage 2 "
            f"trains on {data_dir} with the checkpoint's normalizer (--stage1-other-data)")
    elif have != want:
        raise ckpt_io.CheckpointError(f"--stage1 {ck.path}: trained on other episodes than {data_dir} splits into "
                                      f"(its train/val lists differ); stage 2 must see stage 1's split")
    # the same names could hold other demonstrations: the normalizer refitted on these training episodes
    # must be the checkpoint's (a content check of every training motor value's mean and spread)
    motors = model_motors([data.motor[i] for i in train_idx], cfg.data.base_frame, ck.normalizer.base_repr)
    refit = MotorNormalizer.fit(motors, base_frame=cfg.data.base_frame, base_repr=ck.normalizer.base_repr)
    if not other_data and not (np.allclose(refit.mean, ck.normalizer.mean, rtol=0, atol=1e-5)
            and np.allclose(refit.std, ck.normalizer.std, rtol=1e-4, atol=1e-6)):
        worst = int(np.argmax(np.abs(refit.mean - ck.normalizer.mean)))
        raise ckpt_io.CheckpointError(f"--stage1 {ck.path}: {data_dir} holds other demonstrations under the same "
                                      f"names (motor {worst}: mean {refit.mean[worst]:.5g} here, "
                                      f"{ck.normalizer.mean[worst]:.5g} in the checkpoint's normalizer)")
    normalizer = ck.normalizer
    if cfg.data.base_repr != ck.normalizer.base_repr:
        normalizer = rebased_normalizer(ck.normalizer, [data.motor[i] for i in train_idx], cfg.data.base_frame,
                                        cfg.data.base_repr)
        log(f"stage 1 saw the base as a {ck.normalizer.base_repr}, stage 2 trains it as a {cfg.data.base_repr}: "
            f"the base x, y, yaw statistics refitted on the training episodes, the rest kept")
    model = ck.build_model("cpu")
    from dataio.fingerprint import dataset_fingerprint

    ckpt_io.save_checkpoint(ckpt_io.step_dir(run_dir, ck.step), model, normalizer, step=ck.step, train_config=cfg,
                            metrics=ck.meta.get("metrics"),
                            data={**(ck.meta.get("data") or {}), **want, "dir": str(data_dir),
                                  "fingerprint": dataset_fingerprint(data_dir),
                                  "stage1_data": (ck.meta.get("data") or {}).get("dir")})
    StagesLog(run_dir).note("stage1", {"updates": ck.step, "from_checkpoint": str(ck.path),
                                     "trained_on": (ck.meta.get("data") or {}).get("dir"),
                                     "other_data": bool(other_data),
                                     "base_repr": ck.normalizer.base_repr,
                                     "val": (ck.meta.get("metrics") or {}).get("val", {})})
    log(f"stage 1: taken from {ck.path} (step {ck.step}); this run starts at stage 2")


def rebased_normalizer(norm: MotorNormalizer, motors: list[np.ndarray], base_frame: str, base_repr: str) -> MotorNormalizer:
    """`norm` with the base x, y, yaw statistics refitted on `motors` (recorded, world frame) seen in
    `base_repr`; every other DoF keeps `norm`'s statistics (the stage-1 model's inputs stay as trained)."""
    refit = MotorNormalizer.fit(model_motors(motors, base_frame, base_repr), base_frame=base_frame, base_repr=base_repr)
    mean, std = norm.mean.copy(), norm.std.copy()
    mean[BASE], std[BASE] = refit.mean[BASE], refit.std[BASE]
    return MotorNormalizer(mean=mean, std=std, base_frame=base_frame, base_repr=base_repr)
