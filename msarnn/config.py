"""Typed training configuration: dataclasses, two named recipes, TOML loading with validation.

    cfg = resolve_config(recipe="cpu", config_file="configs/train_cpu.toml",
                         overrides={"model.variant": "sa", "optim.steps": 200})
    save_config_toml(cfg, run_dir / "config.toml")     # msarnn.config_io: the resolved config, loadable again

A config file is TOML with an optional top-level `recipe = "paper" | "cpu"` and the sections
`[model]`, `[data]`, `[optim]`, `[run]`; every key it sets overrides the recipe's value. Unknown
sections or keys, and values of the wrong type, are errors (`ConfigError`) that name the file, the
key and the allowed keys. Resolution order: recipe (CLI `--recipe`, else the file's `recipe`,
else `default_recipe`; the CLI passes "paper" when CUDA is available, else "cpu") → file → CLI
overrides.

Recipes (see docs/model.md for the measurements behind the `cpu` one):
    paper  the paper's Table I settings: Adam, lr 1e-4, weight decay 1e-5, batch 4, 50K steps,
           128×256 input, full BPTT over whole sequences. Meant for a GPU.
    cpu    designed for a 2-core CPU and ~30-60 min on 54 demonstrations: 32×64 input,
           bf16 autocast for the convolutions, a larger learning rate, per-sequence colour jitter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from dataio import typed_toml
from robot_hal.odometry import BASE_REPRS

MOTOR_TARGETS = ("state", "command")  # [data] target: what the motor output predicts (DataConfig)

VARIANTS = ("msa", "sa", "mono")
RECIPES = ("paper", "cpu")
DEVICES = ("cpu", "cuda")
LR_SCHEDULES = ("constant", "cosine")


class ConfigError(ValueError):
    """An invalid configuration; the message names the file (when any), the key and what is allowed."""


@dataclass(frozen=True)
class ModelConfig:
    """Architecture. Everything here is recorded in every checkpoint and must match on load."""

    variant: str = "msa"                       # msa | sa | mono (see msarnn.model)
    image_height: int = 128                    # H: model input rows (episodes are resized to it)
    image_width: int = 256                     # W: model input columns
    num_points: int = 6                        # N attention points per image
    channels: tuple[int, ...] = (16, 32, 32)   # output channels of the three 3×3 CNN stages
    strides: tuple[int, ...] = (1, 1, 1)       # their strides; Queries are upsampled to H×W (msarnn.attention)
    padding: str = "replicate"                 # padding mode of the 3×3 convolutions: replicate | zeros
    temperature: float = 0.001                 # T of the spatial softmax
    attention_gain_init: float = 0.01          # initial γ of the attention map's final BatchNorm (msarnn.attention)
    point_hidden: int = 64                     # hidden/cell size of each low-level point LSTM
    motor_hidden: int = 64                     # hidden/cell size of the low-level motor LSTM
    motor_dim: int = 13                        # D
    chunk_horizon: int = 0                     # H: an auxiliary linear head on the motor LSTM's hidden state predicts
                                               # R_{t+1..t+H} (an action chunk) in training; 0 = no head (the paper's
                                               # model). The online policy still acts on R̂_{t+1} (msarnn.loss)


@dataclass(frozen=True)
class DataConfig:
    """Episodes → training sequences."""

    val_fraction: float = 0.1      # share of episodes held out for validation (at least 1 when > 0)
    window: int = 0                # 0: whole sequences (full BPTT); > 0: random windows of this length
    brightness: float = 0.0        # per-sequence brightness factor drawn from [1-b, 1+b]
    contrast: float = 0.0          # per-sequence contrast factor drawn from [1-c, 1+c]
    color: float = 0.0             # per-sequence, per-RGB-channel gain drawn from [1-g, 1+g]
    shift_px: int = 0              # per-sequence image shift of up to ±shift_px pixels (both axes)
    zoom_out: float = 0.0          # per-sequence zoom-out by a scale drawn from [1-z, 1] (the scene as from further
                                   # away: msarnn.augment.zoom_out); stage 2's cached copies never zoom
    zoom_prob: float = 1.0         # share of the sequences zoomed out (drawn per sequence); the rest keep the true
                                   # scale, so the encoder also learns the near, grasping views as they are
    zoom_focus: tuple[float, ...] = ()  # the point the zoom shrinks about, (row, col) normalized like the keypoints
                                   # (may lie outside [0, 1]): () = the image centre (the recipes before 2026-12-25);
                                   # the robot's drive focus (`scripts/drive_focus.py`: the horizon straight ahead,
                                   # above the image for a camera pitched down) = the scene as from further back
                                   # along the drive. Also the focus of stage 2's synthesised approaches
    backdrop: float = 0.0          # probability per sequence of one static rectangle of a random colour (20-60 % of
                                   # each side, the same in both eyes) that covers none of the task keypoints: a
                                   # backdrop or board the encoder must look past (msarnn.augment.paint_backdrop)
    motor_noise: float = 0.0       # std of Gaussian noise added to the motor *inputs* R_t (normalized units)
    motor_offset_noise: float = 0.0  # std of a per-sequence constant offset added to those inputs (normalized)
    base_frame: str = "start"      # base pose as the model sees it: start (odometry: relative to the episode's
                                   # first step, the default) | world (the twin's world frame; comparison only)
    base_repr: str = "pose"        # base x, y, yaw as a pose | velocity (the per-step displacement in the robot's
                                   # own frame; the base drives until the images say stop: docs/model.md)
    target: str = "state"          # what the motor output is trained to predict: state (the next observed R_t+1,
                                   # the paper's) | command (the target the demonstrator sent after observing R_t,
                                   # as ACT's and LeRobot's actions: where it differs from the state reached — a
                                   # press, a squeeze — the policy learns to command it; inputs stay the states)


@dataclass(frozen=True)
class OptimConfig:
    lr: float = 1e-4
    weight_decay: float = 1e-5     # Adam's L2 term (torch.optim.Adam weight_decay), as in the paper
    batch_size: int = 4            # B sequences per step
    steps: int = 50_000
    lr_schedule: str = "constant"  # constant | cosine (cosine decays to lr_min_ratio·lr at the end)
    lr_min_ratio: float = 0.1
    warmup_steps: int = 0          # linear learning-rate warm-up
    grad_clip: float = 0.0         # max global gradient norm; 0 disables clipping
    alpha_start: float = 1e-4      # weight of L_p at step 0 ...
    alpha_end: float = 0.1         # ... rising geometrically to this ...
    alpha_ramp_fraction: float = 0.5  # ... at this fraction of `steps`, then held
    smooth_weight: float = 0.1     # weight of the smoothing term inside L_j (paper: 0.1)
    keypoint_weight: float = 0.0   # TWIN-ONLY aid, 0 = off: weight of L_k, the squared error between the first K
                                   # attention points of each eye and the image positions of the task's K keypoints
                                   # (datasets' `keypoints_px`; msarnn.loss). Not the paper's; needs privileged data.
    chunk_weight: float = 0.0      # weight of L_c, the action-chunk term (needs model.chunk_horizon > 0; msarnn.loss)


@dataclass(frozen=True)
class RunConfig:
    seed: int = 0
    device: str = "cpu"            # cpu | cuda
    threads: int = 0               # torch intra-op threads; 0 keeps torch's default
    bf16: bool = False             # bf16 autocast for the CNN stages (the attention head stays fp32)
    compile: bool = False          # torch.compile the image encoder used in training steps
    checkpoint_every: int = 1000   # K: steps between checkpoints (a final one is always written)
    val_every: int = 500           # steps between validation passes
    log_every: int = 10            # steps between progress lines / CSV rows
    keep_checkpoints: int = 2      # most recent step checkpoints kept on disk


@dataclass(frozen=True)
class StageTwoConfig:
    """Stage 2 (msarnn.stage2): after optim.steps of stage 1, the encoder is frozen, the attention points of
    every frame are cached once (plus `copies` colour-jittered copies of each training episode), and only
    the hierarchical LSTM (and the chunk head) is trained on whole episodes with full BPTT, continuing
    from stage 1's weights. Its steps are numbered after stage 1's: optim.steps + 1 .. optim.steps + steps."""

    steps: int = 0                 # updates of stage 2; 0 = no stage 2 (the model is stage 1's)
    batch_size: int = 8            # whole episodes per update
    lr: float = 1e-3               # Adam peak learning rate (warm-up, then cosine to lr_min_ratio·lr)
    lr_min_ratio: float = 0.05
    warmup_steps: int = 50
    weight_decay: float = 1e-5
    grad_clip: float = 1.0         # max global gradient norm; 0 disables clipping
    alpha: float = 0.1             # weight of L_p (targets: the cached points at t+1, fixed)
    point_input_lr: float = 1.0    # learning-rate multiplier of the point LSTMs' input weights (W_ih of lstm_left /
                                   # lstm_right). Points live in [0, 1] and move a fraction of a pixel with the object's
                                   # depth; for Adam a multiplier s is the same as feeding the points scaled by s (the
                                   # motors are z-scored). 1 = every HLSTM weight alike (the recipe's)
    object_weight: float = 0.0     # twin-only: weight of the object probe's term (msarnn.object_probe: a linear read-out
                                   # of the motor LSTM's state predicts where the keypoints are in this episode against
                                   # the average demonstration at the same step); needs keypoints_px. 0 = off (the recipe's)
    point_noise: float = 0.0       # std of Gaussian noise added per step and coordinate to the cached points fed to the
                                   # HLSTM (image fractions, [0, 1]; L_p's targets stay clean): so that the recurrent core
                                   # cannot tell a training episode by its points' fine detail. 0 = off (the recipe's)
    free_run: float = 0.0          # share of each batch's sequences whose motor input after step 0 is the model's own
                                   # previous prediction (detached; msarnn.stage2.free_running) instead of the
                                   # demonstration's state, targets the demonstration's: teacher forcing lets the core
                                   # read where to go from the motor history, which the online policy never has.
                                   # 0 = teacher-forced throughout (the recipe's)
    copies: int = 3                # colour-jittered copies per training episode, besides the clean one
    points_bf16: bool = False      # run the frozen encoder under bf16 autocast for the cache; the online policy of a
                                   # stage-2 checkpoint runs it the same way (msarnn.online.train_bf16). Off: eager bf16
                                   # convolutions are ~40× slower than float32 on this CPU (docs/benchmarks.md)
    # longer approaches synthesised from the demonstrations (msarnn.approach.extended_approach; issue 21): per
    # training episode `approach_copies` sequences that start up to `approach_extend` m further back, the first
    # frame zoomed out as from there and growing back while the base drives the extra distance; 0 = none
    approach_copies: int = 0
    approach_extend: float = 0.0   # m, the largest extra distance (drawn uniformly in [0, approach_extend])
    approach_depth: float = 1.1    # m, camera-to-object distance in the first frame (the zoom's scale: Z / (Z + d))
    approach_depth_at_goal: bool = False  # approach_depth is that distance where the demonstration's drive ends
                                   # instead: each episode's first frame then sits approach_depth + its own
                                   # forward travel away (demonstrations that start at different distances)
    checkpoint_every: int = 250
    val_every: int = 250


@dataclass(frozen=True)
class StageThreeConfig:
    """Stage 3 (issue 20; off by default): after stage 2, the whole model — encoder unfrozen — fine-tuned on
    whole episodes (window 0, full BPTT) or windows, with stage 1's loss (keypoint term included) at α
    fixed to stage 1's last value, stage 1's augmentation and motor-input noise, and its own small
    learning rate. Numbered after stage 2's updates. Shipped only where closed-loop validation says so."""

    steps: int = 0                 # updates of stage 3; 0 = none (the model is stage 2's)
    batch_size: int = 4            # sequences per update
    window: int = 0                # 0: whole episodes; > 0: random windows of this length
    lr: float = 1e-4               # Adam peak learning rate (warm-up, then cosine to lr_min_ratio·lr)
    lr_min_ratio: float = 0.1
    warmup_steps: int = 20
    checkpoint_every: int = 100
    val_every: int = 100


@dataclass(frozen=True)
class TrainConfig:
    recipe: str = "paper"
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    run: RunConfig = field(default_factory=RunConfig)
    stage2: StageTwoConfig = field(default_factory=StageTwoConfig)
    stage3: StageThreeConfig = field(default_factory=StageThreeConfig)


def paper_recipe() -> TrainConfig:
    """Table I of the paper. lr/wd/batch/steps/optimizer are the paper's; the rest are our defaults."""
    return TrainConfig(
        recipe="paper",
        model=ModelConfig(image_height=128, image_width=256),
        data=DataConfig(val_fraction=0.1, window=0, base_frame="start"),
        optim=OptimConfig(lr=1e-4, weight_decay=1e-5, batch_size=4, steps=50_000),
        run=RunConfig(device="cuda", checkpoint_every=2000, val_every=1000, log_every=50),
    )


def cpu_recipe() -> TrainConfig:
    """Designed for this 2-core CPU by measurement (docs/model.md, "The cpu recipe").

    * 32×64 input and stage strides (1, 2, 2): full-resolution feature maps are what a training step
      spends its time on (BatchNorm and elementwise passes, not FLOPs); the Key stays at 32×64.
    * 50-step windows instead of whole 150-step episodes: 3× cheaper steps, and at an equal number of
      frames processed the validation error on whole episodes fell ~2× faster than with full BPTT.
    * lr 3e-3 (cosine to 5 %, 50 warm-up steps, gradient clipping at 1): ~5× lower validation error
      than 1e-3 after the same 240 steps.
    * Gaussian noise on the motor inputs, targets clean: per step (std 0.1, normalized units; 2× lower
      validation error) and a constant offset per sequence (std 0.1), which the model cannot average
      away and so learns to steer a perturbed state back to the demonstrations (removed a 7.8 cm
      closed-loop drift of the base).
    * Per-sequence colour jitter, identical over time and across the eyes; no image shift (it moves
      the points that encode where the object is).
    * bf16 autocast for the CNN stages; one thread (two threads were 4× *slower* per step whenever
      another process shared the machine; torch's small LSTM ops suffer most).
    * torch.compile of the encoder: 2.0× faster steps than eager bf16, measured in one run
      (benchmarks/bench_train_levers.py, docs/benchmarks.md); the first step compiles (~15-60 s).
    * the base pose in the odometry frame (base_frame "start"): relative to the episode's first step.
    * staged (msarnn.stage2): after stage 1, 1,500 updates of the hierarchical LSTM alone on the frozen
      encoder's cached points of whole episodes (batch 16, Adam 1e-3 cosine, 3 colour-jittered copies),
      continuing from stage 1: take_kettle validation 1/16 → 15/16 (batch 8: 13/16; docs/results.md).
    """
    return TrainConfig(
        recipe="cpu",
        model=ModelConfig(image_height=32, image_width=64, strides=(1, 2, 2)),
        data=DataConfig(val_fraction=0.1, window=50, brightness=0.2, contrast=0.2, color=0.1, shift_px=0,
                        motor_noise=0.1, motor_offset_noise=0.1, base_frame="start"),
        optim=OptimConfig(lr=3e-3, weight_decay=1e-5, batch_size=4, steps=2400, lr_schedule="cosine",
                          lr_min_ratio=0.05, warmup_steps=50, grad_clip=1.0, alpha_ramp_fraction=0.5),
        run=RunConfig(device="cpu", threads=1, bf16=True, compile=True, checkpoint_every=200,
                      val_every=200, log_every=20),
        stage2=StageTwoConfig(steps=1500, batch_size=16, lr=1e-3, lr_min_ratio=0.05, warmup_steps=50, weight_decay=1e-5,
                              grad_clip=1.0, alpha=0.1, copies=3, points_bf16=False, checkpoint_every=250,
                              val_every=250),
    )


RECIPE_BUILDERS = {"paper": paper_recipe, "cpu": cpu_recipe}


def recipe(name: str) -> TrainConfig:
    if name not in RECIPE_BUILDERS:
        raise ConfigError(f"unknown recipe {name!r}; allowed: {list(RECIPE_BUILDERS)}")
    return RECIPE_BUILDERS[name]()


# ----------------------------------------------------------------------------------------------
# dict <-> dataclass with validation

def _update_section(section, values: dict, where: str):
    """`section` (a dataclass) overlaid with one TOML table, parsed by its type hints (dataio.typed_toml)."""
    return typed_toml.from_table(type(section), values, where, ConfigError, base=section)


SECTIONS = ("model", "data", "optim", "run", "stage2", "stage3")


def apply_dict(cfg: TrainConfig, values: dict, source: str = "<dict>") -> TrainConfig:
    """Overlay a nested dict ({"model": {...}, ...}, optional "recipe") onto `cfg`; validate types."""
    typed_toml.check_keys(values, ["recipe", *SECTIONS], source, ConfigError, what="top-level keys")
    changes = {}
    for name in SECTIONS:
        if name in values:
            changes[name] = _update_section(getattr(cfg, name), values[name], f"{source}: [{name}]")
    if "recipe" in values:
        changes["recipe"] = typed_toml.coerce(values["recipe"], str, f"{source}: recipe", ConfigError)
    return replace(cfg, **changes)


def apply_overrides(cfg: TrainConfig, overrides: dict[str, object], source: str = "command line") -> TrainConfig:
    """Dotted-key overrides, e.g. {"model.variant": "sa", "optim.steps": 100}; None values are skipped."""
    nested: dict[str, dict] = {}
    for dotted, value in overrides.items():
        if value is None:
            continue
        section, _, key = dotted.partition(".")
        nested.setdefault(section, {})[key] = value
    return apply_dict(cfg, nested, source)


def validate(cfg: TrainConfig, source: str = "config") -> TrainConfig:
    """Range checks across fields; returns cfg unchanged or raises ConfigError."""
    m, d, o, r, s2 = cfg.model, cfg.data, cfg.optim, cfg.run, cfg.stage2

    def need(cond: bool, msg: str):
        if not cond:
            raise ConfigError(f"{source}: {msg}")

    need(cfg.recipe in RECIPES, f"recipe {cfg.recipe!r} not in {list(RECIPES)}")
    need(m.variant in VARIANTS, f"[model] variant {m.variant!r} not in {list(VARIANTS)}")
    need(m.image_height >= 4 and m.image_width >= 4, f"[model] image size {m.image_height}×{m.image_width} must be at least 4×4")
    need(m.num_points >= 1, f"[model] num_points must be ≥ 1, got {m.num_points}")
    need(len(m.channels) == 3 and all(c >= 1 for c in m.channels),
         f"[model] channels must be three positive integers (one per CNN stage), got {list(m.channels)}")
    need(len(m.strides) == 3 and all(1 <= v <= 4 for v in m.strides),
         f"[model] strides must be three integers in 1..4, got {list(m.strides)}")
    need(m.padding in ("replicate", "zeros"), f"[model] padding {m.padding!r} not in ['replicate', 'zeros']")
    need(m.temperature > 0, f"[model] temperature must be > 0, got {m.temperature}")
    need(m.attention_gain_init > 0, f"[model] attention_gain_init must be > 0, got {m.attention_gain_init}")
    need(m.point_hidden >= 1 and m.motor_hidden >= 1, "[model] point_hidden and motor_hidden must be ≥ 1")
    need(m.motor_dim >= 1, f"[model] motor_dim must be ≥ 1, got {m.motor_dim}")
    need(m.chunk_horizon >= 0, f"[model] chunk_horizon must be ≥ 0 (0 = no chunk head), got {m.chunk_horizon}")
    need(0.0 <= d.val_fraction < 1.0, f"[data] val_fraction must be in [0, 1), got {d.val_fraction}")
    need(d.window == 0 or d.window >= 3, f"[data] window must be 0 (whole sequences) or ≥ 3, got {d.window}")
    for k in ("brightness", "contrast", "color"):
        need(0.0 <= getattr(d, k) < 1.0, f"[data] {k} must be in [0, 1), got {getattr(d, k)}")
    need(d.shift_px >= 0, f"[data] shift_px must be ≥ 0, got {d.shift_px}")
    need(0.0 <= d.zoom_out < 1.0, f"[data] zoom_out must be in [0, 1), got {d.zoom_out}")
    need(0.0 <= d.zoom_prob <= 1.0, f"[data] zoom_prob must be a probability in [0, 1], got {d.zoom_prob}")
    need(len(d.zoom_focus) in (0, 2) and all(math.isfinite(v) and abs(v) <= 5.0 for v in d.zoom_focus),
         f"[data] zoom_focus must be [] (the image centre) or [row, col], each finite within ±5 (normalized "
         f"image coordinates), got {list(d.zoom_focus)}")
    need(0.0 <= d.backdrop <= 1.0, f"[data] backdrop must be a probability in [0, 1], got {d.backdrop}")
    need(d.motor_noise >= 0 and d.motor_offset_noise >= 0,
         f"[data] motor_noise and motor_offset_noise must be ≥ 0, got {d.motor_noise}, {d.motor_offset_noise}")
    need(d.base_frame in ("world", "start"), f"[data] base_frame {d.base_frame!r} not in ['world', 'start']")
    need(d.base_frame == "world" or m.motor_dim == 13, "[data] base_frame = 'start' needs model.motor_dim = 13")
    need(d.base_repr in BASE_REPRS, f"[data] base_repr {d.base_repr!r} not in {list(BASE_REPRS)}")
    need(d.base_repr == "pose" or m.motor_dim == 13, "[data] base_repr = 'velocity' needs model.motor_dim = 13")
    need(d.target in MOTOR_TARGETS, f"[data] target {d.target!r} not in {list(MOTOR_TARGETS)}")
    need(o.lr > 0 and o.weight_decay >= 0, "[optim] lr must be > 0 and weight_decay ≥ 0")
    need(o.batch_size >= 1 and o.steps >= 1, "[optim] batch_size and steps must be ≥ 1")
    need(o.lr_schedule in LR_SCHEDULES, f"[optim] lr_schedule {o.lr_schedule!r} not in {list(LR_SCHEDULES)}")
    need(0 <= o.lr_min_ratio <= 1, f"[optim] lr_min_ratio must be in [0, 1], got {o.lr_min_ratio}")
    need(o.warmup_steps >= 0 and o.grad_clip >= 0, "[optim] warmup_steps and grad_clip must be ≥ 0")
    need(0 < o.alpha_start and 0 < o.alpha_end, "[optim] alpha_start and alpha_end must be > 0")
    need(0 <= o.alpha_ramp_fraction <= 1, f"[optim] alpha_ramp_fraction must be in [0, 1], got {o.alpha_ramp_fraction}")
    need(o.smooth_weight >= 0, "[optim] smooth_weight must be ≥ 0")
    need(o.keypoint_weight >= 0 and math.isfinite(o.keypoint_weight), "[optim] keypoint_weight must be a finite number ≥ 0")
    need(o.chunk_weight >= 0 and math.isfinite(o.chunk_weight), "[optim] chunk_weight must be a finite number ≥ 0")
    need(o.chunk_weight == 0 or m.chunk_horizon > 0,
         f"[optim] chunk_weight = {o.chunk_weight} needs a chunk head: set [model] chunk_horizon > 0 (or the weight to 0)")
    need(d.window == 0 or m.chunk_horizon < d.window,
         f"[model] chunk_horizon = {m.chunk_horizon} must be shorter than [data] window = {d.window}")
    need(r.device in DEVICES, f"[run] device {r.device!r} not in {list(DEVICES)}")
    need(r.threads >= 0, "[run] threads must be ≥ 0")
    for k in ("checkpoint_every", "val_every", "log_every", "keep_checkpoints"):
        need(getattr(r, k) >= 1, f"[run] {k} must be ≥ 1, got {getattr(r, k)}")
    need(s2.steps >= 0, f"[stage2] steps must be ≥ 0 (0 = no stage 2), got {s2.steps}")
    need(s2.batch_size >= 1, f"[stage2] batch_size must be ≥ 1, got {s2.batch_size}")
    need(s2.lr > 0 and math.isfinite(s2.lr) and s2.weight_decay >= 0, "[stage2] lr must be > 0 and weight_decay ≥ 0")
    need(0 <= s2.lr_min_ratio <= 1, f"[stage2] lr_min_ratio must be in [0, 1], got {s2.lr_min_ratio}")
    need(s2.warmup_steps >= 0 and s2.grad_clip >= 0, "[stage2] warmup_steps and grad_clip must be ≥ 0")
    need(s2.alpha >= 0 and math.isfinite(s2.alpha), f"[stage2] alpha must be a finite number ≥ 0, got {s2.alpha}")
    need(s2.copies >= 0, f"[stage2] copies must be ≥ 0, got {s2.copies}")
    need(0.0 <= s2.object_weight <= 100.0 and math.isfinite(s2.object_weight),
         f"[stage2] object_weight must be in [0, 100] (0 = no object probe), got {s2.object_weight}")
    need(0 <= s2.free_run <= 1 and math.isfinite(s2.free_run),
         f"[stage2] free_run must be in [0, 1] (a share of the batch's sequences), got {s2.free_run}")
    need(s2.free_run == 0 or d.target == "state" or d.base_repr == "pose",
         "[stage2] free_run > 0 with [data] target = 'command' needs base_repr = 'pose' (a commanded base "
         "displacement is not the observed one the input carries)")
    need(0 <= s2.point_noise <= 0.1 and math.isfinite(s2.point_noise),
         f"[stage2] point_noise must be in [0, 0.1] (a std in image fractions), got {s2.point_noise}")
    need(0 < s2.point_input_lr <= 100 and math.isfinite(s2.point_input_lr),
         f"[stage2] point_input_lr must be in (0, 100], got {s2.point_input_lr}")
    need(s2.approach_copies >= 0, f"[stage2] approach_copies must be ≥ 0, got {s2.approach_copies}")
    need(0.0 <= s2.approach_extend <= 2.0, f"[stage2] approach_extend must be in [0, 2] m, got {s2.approach_extend}")
    need(s2.approach_depth > 0, f"[stage2] approach_depth must be > 0 m, got {s2.approach_depth}")
    s3 = cfg.stage3
    need(s3.steps >= 0, f"[stage3] steps must be ≥ 0 (0 = no stage 3), got {s3.steps}")
    need(s3.steps == 0 or s2.steps >= 1, "[stage3] steps > 0 needs [stage2] steps ≥ 1 (stage 3 fine-tunes stage 2's model)")
    need(s3.batch_size >= 1, f"[stage3] batch_size must be ≥ 1, got {s3.batch_size}")
    need(s3.window == 0 or s3.window >= 3, f"[stage3] window must be 0 (whole episodes) or ≥ 3, got {s3.window}")
    need(s3.lr > 0 and math.isfinite(s3.lr), f"[stage3] lr must be a finite number > 0, got {s3.lr}")
    need(0 <= s3.lr_min_ratio <= 1, f"[stage3] lr_min_ratio must be in [0, 1], got {s3.lr_min_ratio}")
    need(s3.warmup_steps >= 0, f"[stage3] warmup_steps must be ≥ 0, got {s3.warmup_steps}")
    for k in ("checkpoint_every", "val_every"):
        need(getattr(s3, k) >= 1, f"[stage3] {k} must be ≥ 1, got {getattr(s3, k)}")
    need(s2.approach_copies == 0 or (s2.approach_extend > 0 and m.motor_dim == 13),
         "[stage2] approach_copies > 0 needs approach_extend > 0 and model.motor_dim = 13")
    for k in ("checkpoint_every", "val_every"):
        need(getattr(s2, k) >= 1, f"[stage2] {k} must be ≥ 1, got {getattr(s2, k)}")
    _check_sizes(cfg, need)
    return cfg


# Upper bounds that no real run reaches: a typo (or a corrupt file) is an error at load, not an
# out-of-memory crash an hour into a run.
SIZE_LIMITS = {"model.image_height": 2048, "model.image_width": 2048, "model.num_points": 256,
               "model.point_hidden": 4096, "model.motor_hidden": 4096, "model.motor_dim": 1024,
               "model.chunk_horizon": 1000,
               "data.window": 1_000_000, "data.shift_px": 4096, "optim.batch_size": 65536,
               "optim.steps": 10**9, "run.threads": 4096, "stage2.steps": 10**9, "stage2.batch_size": 65536,
               "stage2.copies": 64, "stage2.approach_copies": 64, "stage3.steps": 10**9, "stage3.batch_size": 65536,
               "stage3.window": 1_000_000}


def _check_sizes(cfg: TrainConfig, need) -> None:
    for dotted, hi in SIZE_LIMITS.items():
        section, key = dotted.split(".")
        v = getattr(getattr(cfg, section), key)
        need(v <= hi, f"[{section}] {key} = {v} is too large; allowed at most {hi}")
    need(all(c <= 1024 for c in cfg.model.channels), f"[model] channels {list(cfg.model.channels)}: each at most 1024")


def load_toml(path: str | Path) -> dict:
    return typed_toml.read_toml(path, ConfigError, "config file")


def resolve_config(recipe_name: str | None = None, config_file: str | Path | None = None,
                   overrides: dict[str, object] | None = None, default_recipe: str = "paper") -> TrainConfig:
    """recipe → file → overrides, validated. See the module docstring for the order."""
    file_values = load_toml(config_file) if config_file is not None else {}
    name = recipe_name or file_values.get("recipe") or default_recipe
    if not isinstance(name, str) or name not in RECIPE_BUILDERS:
        raise ConfigError(f"{config_file or 'command line'}: unknown recipe {name!r}; allowed: {list(RECIPE_BUILDERS)}")
    cfg = recipe(name)
    if file_values:
        cfg = apply_dict(cfg, {k: v for k, v in file_values.items() if k != "recipe"} | {"recipe": name},
                         str(config_file))
    if overrides:
        cfg = apply_overrides(cfg, overrides)
    return validate(cfg, str(config_file) if config_file else "config")
