"""Typed configuration of the baselines: a model section per baseline, data, optim, run; TOML loading.

    cfg = resolve_baseline_config("act", config_file="configs/baselines/act.toml",
                                  overrides={"optim.steps": 200})
    save_baseline_config_toml(cfg, run_dir / "config.toml")

A config file is TOML with the sections `[model]`, `[data]`, `[optim]`, `[run]` and an optional
top-level `variant = "act" | "act_ap" | "dp"`; every key it sets overrides the variant's recipe.
Unknown sections or keys and values of the wrong type are errors (msarnn.config.ConfigError) naming
the file and key: the project's one typed loader (dataio.typed_toml), as for MSARNN's config.

Published defaults and what this CPU forced us to reduce (also written into every model card):

ACT (Zhao et al. 2023; LeRobot's ACTConfig)            published        here
    backbone                                          ResNet-18, 64-512 ch, ImageNet   ResNet-18, 16-128 ch, random init
    stem                                              7×7/2 + max-pool  3×3/1, no pool (32×64 input: a 4×8 map)
    d_model / heads / feed-forward                    512 / 8 / 3200    128 / 8 / 256
    encoder / decoder / CVAE-encoder layers           4 / 7 (LeRobot 1) / 4   4 / 1 / 4
    latent, chunk K, KL weight, L1, dropout           32, 100, 10, L1, 0.1   unchanged
    temporal ensembling k                             0.01              unchanged
    optimizer                                         AdamW lr 1e-5, wd 1e-4, batch 8   AdamW lr 3e-4 cosine, batch 8
DP (Chi et al. 2023, CNN variant; LeRobot's DiffusionConfig)
    backbone                                          ResNet-18 GroupNorm, spatial softmax 32 kp   16-128 ch, same head
    crop                                              random 84→76 (≈0.9)   random 0.9 of 32×64
    U-Net down dims                                   (256, 512, 1024) (LeRobot 512-2048)   (32, 64, 128)
    step embedding, kernel, groups                    128 (256 paper), 5, 8   64, 5, 8
    obs horizon / predicted / executed                2 / 16 / 8        unchanged
    train timesteps, schedule, prediction             100, squaredcos_cap_v2, ε   unchanged
    sampling                                          DDPM 100 (DDIM 10 in the paper's real runs)   DDIM 10
    EMA of the weights                                power 0.75        none (1,000-step budget)
    optimizer                                         AdamW lr 1e-4, wd 1e-6, batch 64  AdamW lr 5e-4 cosine, batch 16
The learning rates are raised for the same reason as MSARNN's cpu recipe (lr 3e-3 instead of the
paper's 1e-4): the budget is 1,000 steps, not 100k.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from dataio import typed_toml
from msarnn.config import ConfigError, _update_section, load_toml
from msarnn.config_io import config_to_dict
from msarnn.baselines import BASELINE_VARIANTS
from dataio.atomic import atomic_write_text


@dataclass(frozen=True)
class ACTConfig:
    """ACT and ACT+AP. Recorded in every checkpoint; must match on load."""

    variant: str = "act"              # act | act_ap (visual tokens = the frozen MSA attention points)
    image_height: int = 32            # H: model input rows (episodes are resized to it)
    image_width: int = 64             # W
    motor_dim: int = 13               # D
    backbone_width: int = 16          # ResNet-18 stage widths w, 2w, 4w, 8w (published 64: 64-512)
    stem_stride: int = 1              # 1: 3×3/1 stem and no max-pool (a 4×8 map at 32×64); 2: 7×7/2 + max-pool
    d_model: int = 128                # transformer width (published 512)
    n_heads: int = 8
    dim_feedforward: int = 256        # (published 3200)
    n_encoder_layers: int = 4
    n_decoder_layers: int = 1         # LeRobot's 1 (the original code's 7 leave all but the first unused)
    n_vae_encoder_layers: int = 4
    latent_dim: int = 32
    chunk_size: int = 100             # K future targets predicted per query
    dropout: float = 0.1
    kl_weight: float = 10.0
    temporal_ensemble_k: float = 0.01  # run time: weight exp(-k·i) of the i-th oldest prediction
    # ACT+AP only: the frozen MSA encoder copied from an MSARNN checkpoint (its architecture)
    num_points: int = 0               # N points per eye (0 for act)
    ap_channels: tuple[int, ...] = (16, 32, 32)
    ap_strides: tuple[int, ...] = (1, 2, 2)
    ap_padding: str = "replicate"
    ap_temperature: float = 0.001
    ap_bf16: bool = True              # run the MSA's CNN stages in bf16 autocast, as it was trained


@dataclass(frozen=True)
class DPConfig:
    """Diffusion Policy (CNN / U-Net). Recorded in every checkpoint; must match on load."""

    variant: str = "dp"
    image_height: int = 32
    image_width: int = 64
    motor_dim: int = 13
    backbone_width: int = 16
    stem_stride: int = 1
    crop_ratio: float = 0.9           # random crop of this share of H and W in training, centre crop at run time
    keypoints: int = 32               # spatial-softmax keypoints per camera
    feature_dim: int = 64             # per-camera feature after the keypoint projection
    n_obs_steps: int = 2              # T_o
    horizon: int = 16                 # T_p actions predicted
    n_action_steps: int = 8           # T_a actions executed before the next query
    down_dims: tuple[int, ...] = (32, 64, 128)
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 64
    num_train_timesteps: int = 100
    num_inference_steps: int = 10     # DDIM steps at run time
    clip_sample: float = 5.0          # clamp of the denoised (z-scored) sample; 0 disables

    @property
    def num_points(self) -> int:
        return 0


@dataclass(frozen=True)
class BaselineDataConfig:
    val_fraction: float = 0.1
    base_frame: str = "start"         # odometry frame, as MSARNN's recipes
    msa_checkpoint: str = ""          # act_ap only: the trained MSARNN (msa) checkpoint whose frozen encoder gives
                                      # the attention points; its architecture is copied into [model] ap_*


@dataclass(frozen=True)
class BaselineOptimConfig:
    lr: float = 3e-4
    weight_decay: float = 1e-4
    betas: tuple[float, ...] = (0.9, 0.999)
    batch_size: int = 8
    steps: int = 1000
    lr_schedule: str = "cosine"       # constant | cosine (to lr_min_ratio·lr)
    lr_min_ratio: float = 0.05
    warmup_steps: int = 50
    grad_clip: float = 10.0           # 0 disables


@dataclass(frozen=True)
class BaselineRunConfig:
    seed: int = 0
    device: str = "cpu"
    threads: int = 1
    bf16: bool = True                 # bf16 autocast for the ResNet backbone (CPU, AMX)
    checkpoint_every: int = 250
    val_every: int = 250
    log_every: int = 10
    keep_checkpoints: int = 2


@dataclass(frozen=True)
class BaselineTrainConfig:
    recipe: str = "act"               # the variant whose recipe this started from
    model: ACTConfig | DPConfig = field(default_factory=ACTConfig)
    data: BaselineDataConfig = field(default_factory=BaselineDataConfig)
    optim: BaselineOptimConfig = field(default_factory=BaselineOptimConfig)
    run: BaselineRunConfig = field(default_factory=BaselineRunConfig)


def baseline_recipe(variant: str) -> BaselineTrainConfig:
    """The defaults above for `variant`."""
    if variant not in BASELINE_VARIANTS:
        raise ConfigError(f"unknown baseline variant {variant!r}; allowed: {list(BASELINE_VARIANTS)}")
    if variant == "dp":
        return BaselineTrainConfig(recipe="dp", model=DPConfig(),
                                   optim=BaselineOptimConfig(lr=5e-4, weight_decay=1e-6, betas=(0.95, 0.999),
                                                             batch_size=16, grad_clip=0.0))
    # act_ap: num_points and the ap_* fields are copied from data.msa_checkpoint at training start
    return BaselineTrainConfig(recipe=variant, model=ACTConfig(variant=variant, num_points=6 if variant == "act_ap" else 0))


def _model_class(variant: str):
    return DPConfig if variant == "dp" else ACTConfig


def model_config_from_dict(d: dict, source: str = "<dict>") -> ACTConfig | DPConfig:
    """A checkpoint's "model" object → its validated config (the variant picks the class)."""
    variant = d.get("variant") if isinstance(d, dict) else None
    if variant not in BASELINE_VARIANTS:
        raise ConfigError(f"{source}: [model] variant {variant!r} not in {list(BASELINE_VARIANTS)}")
    cfg = _update_section(_model_class(variant)(), d, f"{source}: [model]")
    validate_model(cfg, source)
    return cfg


def apply_dict(cfg: BaselineTrainConfig, values: dict, source: str) -> BaselineTrainConfig:
    typed_toml.check_keys(values, ["variant", "recipe", "model", "data", "optim", "run"], source, ConfigError,
                          what="top-level keys")
    changes = {}
    for name in ("model", "data", "optim", "run"):
        if name in values:
            changes[name] = _update_section(getattr(cfg, name), values[name], f"{source}: [{name}]")
    if "recipe" in values:
        changes["recipe"] = typed_toml.coerce(values["recipe"], str, f"{source}: recipe", ConfigError)
    return replace(cfg, **changes)


def _need(cond: bool, source: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{source}: {msg}")


def validate_model(m: ACTConfig | DPConfig, source: str = "config") -> None:
    need = lambda cond, msg: _need(cond, source, msg)  # noqa: E731
    need(m.variant in BASELINE_VARIANTS, f"[model] variant {m.variant!r} not in {list(BASELINE_VARIANTS)}")
    need(isinstance(m, _model_class(m.variant)), f"[model] variant {m.variant!r} does not fit a {type(m).__name__}")
    need(8 <= m.image_height <= 1024 and 8 <= m.image_width <= 1024,
         f"[model] image size {m.image_height}×{m.image_width}: each side must be in 8..1024")
    need(1 <= m.motor_dim <= 1024, f"[model] motor_dim must be in 1..1024, got {m.motor_dim}")
    need(1 <= m.backbone_width <= 256, f"[model] backbone_width must be in 1..256, got {m.backbone_width}")
    need(m.stem_stride in (1, 2), f"[model] stem_stride must be 1 or 2, got {m.stem_stride}")
    if isinstance(m, ACTConfig):
        need(1 <= m.d_model <= 4096 and m.d_model % m.n_heads == 0 if m.n_heads >= 1 else False,
             f"[model] d_model {m.d_model} must be in 1..4096 and divisible by n_heads {m.n_heads}")
        need(1 <= m.dim_feedforward <= 16384, f"[model] dim_feedforward must be in 1..16384, got {m.dim_feedforward}")
        for k in ("n_encoder_layers", "n_decoder_layers", "n_vae_encoder_layers"):
            need(1 <= getattr(m, k) <= 32, f"[model] {k} must be in 1..32, got {getattr(m, k)}")
        need(1 <= m.latent_dim <= 1024, f"[model] latent_dim must be in 1..1024, got {m.latent_dim}")
        need(1 <= m.chunk_size <= 1000, f"[model] chunk_size must be in 1..1000, got {m.chunk_size}")
        need(0 <= m.dropout < 1, f"[model] dropout must be in [0, 1), got {m.dropout}")
        need(m.kl_weight >= 0, f"[model] kl_weight must be ≥ 0, got {m.kl_weight}")
        need(m.temporal_ensemble_k >= 0, f"[model] temporal_ensemble_k must be ≥ 0, got {m.temporal_ensemble_k}")
        if m.variant == "act_ap":
            need(1 <= m.num_points <= 256, f"[model] act_ap needs num_points in 1..256 (the MSA's N), got {m.num_points}")
            need(len(m.ap_channels) == 3 and len(m.ap_strides) == 3,
                 "[model] ap_channels and ap_strides must have three entries (the MSA's stages)")
        else:
            need(m.num_points == 0, f"[model] num_points is for act_ap only; act has 0, got {m.num_points}")
    else:
        need(0.5 <= m.crop_ratio <= 1.0, f"[model] crop_ratio must be in [0.5, 1], got {m.crop_ratio}")
        need(1 <= m.keypoints <= 512 and 1 <= m.feature_dim <= 4096, "[model] keypoints and feature_dim must be ≥ 1")
        need(1 <= m.n_obs_steps <= 16, f"[model] n_obs_steps must be in 1..16, got {m.n_obs_steps}")
        levels = len(m.down_dims)
        need(1 <= levels <= 6 and all(1 <= d <= 4096 for d in m.down_dims),
             f"[model] down_dims must be 1-6 channel counts, got {list(m.down_dims)}")
        need(all(d % m.n_groups == 0 for d in m.down_dims) if m.n_groups >= 1 else False,
             f"[model] every down_dims entry must be divisible by n_groups {m.n_groups}")
        need(m.horizon >= 1 and m.horizon % (2 ** (levels - 1)) == 0 and m.horizon <= 1024,
             f"[model] horizon {m.horizon} must be divisible by 2^(levels-1) = {2 ** (levels - 1)}")
        need(1 <= m.n_action_steps <= m.horizon - m.n_obs_steps + 1,
             f"[model] n_action_steps must be in 1..horizon - n_obs_steps + 1 = {m.horizon - m.n_obs_steps + 1}, "
             f"got {m.n_action_steps}")
        need(m.kernel_size % 2 == 1 and 1 <= m.kernel_size <= 31, f"[model] kernel_size must be odd, got {m.kernel_size}")
        need(m.step_embed_dim >= 2 and m.step_embed_dim % 2 == 0, "[model] step_embed_dim must be even and ≥ 2")
        need(1 <= m.num_train_timesteps <= 10000, "[model] num_train_timesteps must be in 1..10000")
        need(1 <= m.num_inference_steps <= m.num_train_timesteps,
             f"[model] num_inference_steps must be in 1..num_train_timesteps ({m.num_train_timesteps})")
        need(m.clip_sample >= 0, "[model] clip_sample must be ≥ 0")


def validate(cfg: BaselineTrainConfig, source: str = "config") -> BaselineTrainConfig:
    validate_model(cfg.model, source)
    d, o, r = cfg.data, cfg.optim, cfg.run
    need = lambda cond, msg: _need(cond, source, msg)  # noqa: E731
    need(0.0 <= d.val_fraction < 1.0, f"[data] val_fraction must be in [0, 1), got {d.val_fraction}")
    need(d.base_frame in ("world", "start"), f"[data] base_frame {d.base_frame!r} not in ['world', 'start']")
    need(cfg.model.variant == "act_ap" or not d.msa_checkpoint,
         f"[data] msa_checkpoint is for act_ap only (variant {cfg.model.variant!r})")
    need(0 < o.lr < 1 and o.weight_decay >= 0, "[optim] lr must be in (0, 1) and weight_decay ≥ 0")
    need(len(o.betas) == 2 and all(0 <= b < 1 for b in o.betas), f"[optim] betas must be two numbers in [0, 1), got {list(o.betas)}")
    need(1 <= o.batch_size <= 65536 and 1 <= o.steps <= 10**9, "[optim] batch_size and steps must be ≥ 1")
    need(o.lr_schedule in ("constant", "cosine"), f"[optim] lr_schedule {o.lr_schedule!r} not in ['constant', 'cosine']")
    need(0 <= o.lr_min_ratio <= 1, f"[optim] lr_min_ratio must be in [0, 1], got {o.lr_min_ratio}")
    need(o.warmup_steps >= 0 and o.grad_clip >= 0, "[optim] warmup_steps and grad_clip must be ≥ 0")
    need(r.device in ("cpu", "cuda"), f"[run] device {r.device!r} not in ['cpu', 'cuda']")
    need(0 <= r.threads <= 4096, "[run] threads must be in 0..4096")
    for k in ("checkpoint_every", "val_every", "log_every", "keep_checkpoints"):
        need(getattr(r, k) >= 1, f"[run] {k} must be ≥ 1, got {getattr(r, k)}")
    return cfg


def resolve_baseline_config(variant: str | None = None, config_file: str | Path | None = None,
                            overrides: dict[str, object] | None = None) -> BaselineTrainConfig:
    """variant's recipe → file → dotted overrides ({"optim.steps": 100}; None values skipped), validated.
    The variant is the argument, else the file's `variant`, else "act"."""
    values = load_toml(config_file) if config_file is not None else {}
    source = str(config_file) if config_file is not None else "config"
    file_variant = values.pop("variant", None)
    if file_variant is not None and variant is not None and file_variant != variant:
        raise ConfigError(f"{source}: variant {file_variant!r} but --variant {variant!r} was given")
    name = variant or file_variant or "act"
    cfg = baseline_recipe(name if isinstance(name, str) else str(name))
    if values:
        cfg = apply_dict(cfg, values, source)
    nested: dict[str, dict] = {}
    for dotted, value in (overrides or {}).items():
        if value is not None:
            section, _, key = dotted.partition(".")
            nested.setdefault(section, {})[key] = value
    if nested:
        cfg = apply_dict(cfg, nested, "command line")
    return validate(cfg, source)


def baseline_config_from_dict(d: dict, source: str = "<dict>") -> BaselineTrainConfig:
    """A saved train config (checkpoint.json's train_config) → validated config."""
    variant = (d.get("model") or {}).get("variant") if isinstance(d, dict) else None
    cfg = baseline_recipe(variant if variant in BASELINE_VARIANTS else "act")
    return validate(apply_dict(cfg, d, source), source)


def config_to_toml(cfg: BaselineTrainConfig) -> str:
    try:
        return typed_toml.to_toml({"recipe": cfg.recipe, **{name: getattr(cfg, name) for name in ("model", "data", "optim", "run")}})
    except ValueError as e:
        raise ConfigError(str(e)) from None


def save_baseline_config_toml(cfg: BaselineTrainConfig, path: str | Path) -> None:
    atomic_write_text(path, config_to_toml(cfg))
