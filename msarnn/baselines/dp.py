"""Diffusion Policy, CNN variant (Chi et al. 2023): observation encoder + conditional 1-D U-Net + DDPM/DDIM.

    model = DiffusionPolicyModel(DPConfig())
    loss = model.loss(left, right, state, actions, generator=g)     # training: ε-prediction MSE
    actions = model.sample(left, right, state, generator=g)          # run time: DDIM, (B, T_p, D)

Shapes: left, right (B, T_o, 3, H, W) float in [0, 1] — the last T_o = n_obs_steps observations,
oldest first; state (B, T_o, D) normalized R; actions (B, T_p, D) normalized targets, T_p = horizon.
Action layout (Diffusion Policy's): the sequence starts at the oldest observation, a_s = R_{s+1}
for s = t−T_o+1 … t−T_o+T_p; the policy executes a_t … a_{t+T_a−1}, i.e. indices T_o−1 … T_o+T_a−2.

Observation encoder (one, shared by both cameras): crop (random in training, centre at run time)
to crop_ratio of H and W → ResNet-18 with GroupNorm (msarnn.baselines.resnet) → spatial softmax
with `keypoints` maps → Linear(2·keypoints → feature_dim) → ReLU. Global condition of the U-Net:
for every observation step [left feature, right feature, state], concatenated over T_o.
Loss: MSE between the U-Net's predicted noise and the noise added at a uniformly drawn timestep.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from msarnn.baselines.config import DPConfig
from msarnn.baselines.diffusion import NoiseSchedule
from msarnn.baselines.resnet import ResNet18, SpatialSoftmax
from msarnn.baselines.unet1d import ConditionalUnet1D


def crop_size(cfg: DPConfig) -> tuple[int, int]:
    return max(8, round(cfg.image_height * cfg.crop_ratio)), max(8, round(cfg.image_width * cfg.crop_ratio))


class ObsEncoder(nn.Module):
    """(M, 3, H, W) → (M, feature_dim). Random crop when `generator` is given (training), else centre."""

    def __init__(self, cfg: DPConfig):
        super().__init__()
        self.config = cfg
        self.crop = crop_size(cfg)
        self.backbone = ResNet18(cfg.backbone_width, "group", cfg.stem_stride)
        with torch.no_grad():
            fh, fw = self.backbone(torch.zeros(1, 3, *self.crop)).shape[-2:]
        self.keypoints = SpatialSoftmax(self.backbone.out_channels, cfg.keypoints, fh, fw)
        self.out = nn.Linear(2 * cfg.keypoints, cfg.feature_dim)
        self.bf16 = False

    def _crop(self, x: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        ch, cw = self.crop
        h, w = x.shape[-2:]
        if generator is None:
            top, left = (h - ch) // 2, (w - cw) // 2
            return x[..., top:top + ch, left:left + cw]
        tops = torch.randint(0, h - ch + 1, (x.shape[0],), generator=generator).tolist()
        lefts = torch.randint(0, w - cw + 1, (x.shape[0],), generator=generator).tolist()
        return torch.stack([img[:, a:a + ch, b:b + cw] for img, a, b in zip(x, tops, lefts)])

    def forward(self, images: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        x = self._crop(images, generator)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16 and x.device.type == "cpu"):
            fmap = self.backbone(x)
        return F.relu(self.out(self.keypoints(fmap.float()).flatten(1)))


class DiffusionPolicyModel(nn.Module):
    def __init__(self, cfg: DPConfig):
        super().__init__()
        self.config = cfg
        self.encoder = ObsEncoder(cfg)
        cond_dim = cfg.n_obs_steps * (2 * cfg.feature_dim + cfg.motor_dim)
        self.unet = ConditionalUnet1D(cfg.motor_dim, cond_dim, tuple(cfg.down_dims), cfg.step_embed_dim,
                                      cfg.kernel_size, cfg.n_groups)
        self.schedule = NoiseSchedule(cfg.num_train_timesteps)

    def set_bf16(self, enabled: bool) -> None:
        self.encoder.bf16 = bool(enabled)

    def condition(self, left, right, state, generator=None) -> torch.Tensor:
        """→ (B, T_o·(2F + D)) global condition."""
        b, to = state.shape[:2]
        both = torch.cat([left.flatten(0, 1), right.flatten(0, 1)], 0)          # (2·B·T_o, 3, H, W)
        feats = self.encoder(both, generator).view(2, b, to, -1)
        return torch.cat([feats[0], feats[1], state], -1).flatten(1)

    def loss(self, left, right, state, actions, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        cond = self.condition(left, right, state, generator)
        b = actions.shape[0]
        noise = torch.randn(actions.shape, generator=generator).to(actions.device)
        t = torch.randint(0, self.config.num_train_timesteps, (b,), generator=generator).to(actions.device)
        pred = self.unet(self.schedule.add_noise(actions, noise, t), t, cond)
        mse = F.mse_loss(pred, noise)
        return {"total": mse, "mse": mse}

    @torch.no_grad()
    def sample(self, left, right, state, generator: torch.Generator | None = None) -> torch.Tensor:
        """DDIM with num_inference_steps → (B, T_p, D) normalized actions."""
        cfg = self.config
        cond = self.condition(left, right, state)
        shape = (state.shape[0], cfg.horizon, cfg.motor_dim)
        return self.schedule.ddim_sample(lambda x, t: self.unet(x, t, cond), shape, cfg.num_inference_steps,
                                         generator=generator, clip=cfg.clip_sample, device=state.device)
