"""Tiny baseline configs and an MSARNN checkpoint to borrow an MSA encoder from (ACT+AP), for fast tests."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from conftest import tiny_model_config, tiny_train_config

from msarnn.baselines.config import (ACTConfig, BaselineDataConfig, BaselineOptimConfig, BaselineRunConfig,
                                     BaselineTrainConfig, DPConfig)
from msarnn.checkpoint import save_checkpoint
from msarnn.data import MotorNormalizer
from msarnn.model import MSARNN


def tiny_act(variant: str = "act", **kw) -> ACTConfig:
    base = dict(variant=variant, image_height=16, image_width=32, backbone_width=4, d_model=16, n_heads=2,
                dim_feedforward=32, n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=4,
                chunk_size=5, dropout=0.1, num_points=3 if variant == "act_ap" else 0,
                ap_channels=(4, 8, 8), ap_strides=(1, 1, 1), ap_bf16=False)
    base.update(kw)
    return ACTConfig(**base)


def tiny_dp(**kw) -> DPConfig:
    base = dict(image_height=16, image_width=32, backbone_width=4, keypoints=4, feature_dim=8, n_obs_steps=2,
                horizon=4, n_action_steps=2, down_dims=(8, 16), n_groups=4, step_embed_dim=8,
                num_train_timesteps=20, num_inference_steps=5)
    base.update(kw)
    return DPConfig(**base)


def tiny_baseline_config(variant: str = "act", steps: int = 6, msa_checkpoint: str = "", **optim) -> BaselineTrainConfig:
    model = tiny_dp() if variant == "dp" else tiny_act(variant)
    o = dict(lr=3e-3, batch_size=4, steps=steps, warmup_steps=0, grad_clip=1.0)
    o.update(optim)
    return BaselineTrainConfig(recipe=variant, model=model,
                               data=BaselineDataConfig(val_fraction=0.25, msa_checkpoint=msa_checkpoint),
                               optim=BaselineOptimConfig(**o),
                               run=BaselineRunConfig(seed=3, threads=1, bf16=False, checkpoint_every=3, val_every=3,
                                                     log_every=2))


def write_msa_checkpoint(folder) -> str:
    """A (random-weight) tiny MSARNN msa checkpoint whose encoder ACT+AP can freeze."""
    cfg = replace(tiny_model_config("msa"), strides=(1, 1, 1))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        model = MSARNN(cfg)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start")
    tc = replace(tiny_train_config("msa"), model=cfg)
    save_checkpoint(folder, model, norm, step=1, train_config=tc)
    return str(folder)
