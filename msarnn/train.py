"""`msarnn train`: fit MSARNN (or an ablation) to demonstration episodes.

    msarnn train --data data/take_kettle --out runs/kettle_msa --recipe cpu
    msarnn train --data data/take_kettle --out runs/kettle_sa --recipe cpu --variant sa --seed 1
    msarnn train --data data/take_kettle --out runs/kettle_msa            # again: resumes where it stopped

The run folder receives:
    config.toml              the resolved configuration (loadable with --config)
    losses.csv, losses.png   train rows every log_every steps, val rows every val_every steps
    checkpoints/step_XXXXXXXX/   every checkpoint_every steps and at the end (msarnn.checkpoint)

Resuming: when the run folder already holds a checkpoint, training continues from the newest one
(`--resume` insists on one existing). Batches are a pure function of (seed, step) (msarnn.data) and
the optimizer state is restored, so a killed and resumed run repeats the uninterrupted run's
steps (bit-identical on the CPU without torch.compile). Options that would change the run
(variant, seed, image size, ...) must match the saved config; steps, device, threads and the
logging/checkpoint cadence may change.

The loop, top to bottom (`train`): resolve the run folder and config → load and resize the
episodes once → split train/val, fit the motor normalizer on train → build model and Adam →
restore the newest checkpoint → for each step: lr and α for the step, batch (whole episodes or
windows), forward with full BPTT over them, L = L_j + α·L_p, backward, clip, Adam step, log,
validate (whole validation episodes), checkpoint.

Staged training (`[stage2] steps` > 0, the cpu recipe's default; msarnn.stage2): after stage 1's
optim.steps, the encoder is frozen, its points cached once for every frame (plus augmented copies),
and only the hierarchical LSTM trains on whole episodes, continuing from stage 1's weights, for
stage2.steps more updates numbered optim.steps + 1 ... Checkpoints of both stages go to the same
folder; a kill anywhere resumes in the right stage (the cache is recomputed, deterministically).
`--stage1 CKPT` starts a run at stage 2 from a finished stage-1 checkpoint (its config and split;
the stage2 section from the recipe or --config). `stages.json` records each stage's updates, wall
time, s/update and final validation figures.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch

from msarnn import checkpoint as ckpt_io
from msarnn.config import SECTIONS, ConfigError, TrainConfig, validate
from msarnn.config_io import config_to_dict, save_config_toml, train_config_from_dict
from msarnn.data import (MotorNormalizer, SequenceSampler, dataset_control_rate, dataset_task, full_sequences,
                         load_episodes, model_motors, split_indices, use_command_targets)
from msarnn.loss import alpha_at, msarnn_loss
from msarnn.interrupts import StopAtCheckpoint, restores_sigint
from msarnn.losslog import CSV_FIELDS, LossLog  # noqa: F401  (CSV_FIELDS: re-exported)
from msarnn.model import MSARNN
from msarnn.schedules import warmup_cosine
from msarnn.object_probe import PROBE_FILE
from msarnn.pace import Pace, log_line
from msarnn.stage2 import PointSampler, cache_points, evaluate_cached, make_probe, stage2_optimizer, stage2_step
from msarnn.staged_run import StagesLog, seed_run_from_stage1
from dataio.progress import log_above, progress

# Fields that may differ between the run that wrote a checkpoint and the one resuming it.
RESUMABLE_CHANGES = {"optim.steps", "run.device", "run.threads", "run.log_every", "run.val_every",
                     "run.checkpoint_every", "run.keep_checkpoints", "run.compile", "stage2.steps",
                     "stage2.checkpoint_every", "stage2.val_every", "stage3.steps", "stage3.checkpoint_every",
                     "stage3.val_every"}

StepCallback = Callable[[int, dict], None]


@dataclass
class TrainResult:
    run_dir: Path
    checkpoint: Path           # the final checkpoint folder
    steps: int                 # steps completed in total
    resumed_from: int          # step the run started from (0 for a fresh run)
    train_metrics: dict        # last logged training metrics
    val_metrics: dict          # last validation metrics (empty without a validation split)



def lr_at(step: int, cfg: TrainConfig) -> float:
    """Learning rate for `step`: linear warm-up, then constant or cosine decay to lr_min_ratio·lr.
    Reads only cfg.optim (lr, warmup_steps, lr_schedule, lr_min_ratio, steps): the baselines' trainer uses it too."""
    o = cfg.optim
    if o.lr_schedule == "constant" and not (o.warmup_steps and step < o.warmup_steps):
        return o.lr
    return warmup_cosine(step, o.steps, o.lr, o.warmup_steps, o.lr_min_ratio)


def lr3_at(k: int, cfg: TrainConfig) -> float:
    """Stage 3's learning rate at its update k (0-based)."""
    s = cfg.stage3
    return warmup_cosine(k, s.steps, s.lr, s.warmup_steps, s.lr_min_ratio)


def build_model(cfg: TrainConfig) -> MSARNN:
    """Seeded initialization without touching the caller's global RNG state."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.run.seed)
        return MSARNN(cfg.model)


@torch.no_grad()
def evaluate(model: MSARNN, batches, alpha: float, smooth_weight: float, device, keypoint_weight: float = 0.0,
             chunk_weight: float = 0.0) -> dict:
    """Mean loss terms over whole validation sequences (eval mode: BatchNorm running stats)."""
    was_training = model.training
    model.eval()
    sums: dict[str, float] = {}
    weight = 0.0
    for batch in batches:
        batch = batch.to(device)
        out, _ = model(batch.left, batch.right, batch.motor_in)  # the states (motor unless target = "command")
        terms = msarnn_loss(out, batch.motor, batch.mask, alpha, smooth_weight, batch.keypoints, keypoint_weight,
                            chunk_weight)
        w = float(batch.mask[:, 1:].sum())
        for k in ("total", "joint", "motor", "smooth", "points", "keypoint", "chunk"):
            if getattr(terms, k) is not None:
                sums[k] = sums.get(k, 0.0) + w * float(getattr(terms, k))
        weight += w
    model.train(was_training)
    return {("loss" if k == "total" else k): v / max(weight, 1.0) for k, v in sums.items()}


def _config_diff(a: TrainConfig, b: TrainConfig, stage2_started: bool = True, stage3_started: bool = True) -> list[str]:
    """What differs between the saved config `a` and the asked-for `b`, beyond RESUMABLE_CHANGES (and,
    before stage 2 / stage 3 has begun, beyond the stage2 / stage3 section: it may still be chosen)."""
    da, db = config_to_dict(a), config_to_dict(b)
    out = []
    for sec in SECTIONS:
        if (sec == "stage2" and not stage2_started) or (sec == "stage3" and not stage3_started):
            continue
        for k in da[sec]:
            if da[sec][k] != db[sec][k] and f"{sec}.{k}" not in RESUMABLE_CHANGES:
                out.append(f"{sec}.{k}: checkpoint {da[sec][k]!r}, now {db[sec][k]!r}")
    return out


def train_step(model: MSARNN, optimizer: torch.optim.Optimizer, batch, step: int, cfg: TrainConfig,
               lr: float | None = None, alpha: float | None = None) -> dict:
    """One optimizer step at `step` (0-based) over one batch of B sequences: the learning-rate schedule
    (lr_at), the loss with its α ramp (msarnn.loss), backward, gradient clipping, Adam. Shared by train()
    and benchmarks/bench_train.py. `lr` / `alpha` given: those instead of the schedules (stage 3).
    Returns the step's metrics; FloatingPointError on a non-finite loss."""
    lr = lr_at(step, cfg) if lr is None else lr
    alpha = alpha_at(step, cfg.optim) if alpha is None else alpha
    for group in optimizer.param_groups:
        group["lr"] = lr
    out, _ = model(batch.left, batch.right, batch.motor_in)  # motor_in: R_t (+ input noise)
    terms = msarnn_loss(out, batch.motor, batch.mask, alpha, cfg.optim.smooth_weight,
                        batch.keypoints, cfg.optim.keypoint_weight, cfg.optim.chunk_weight)
    optimizer.zero_grad(set_to_none=True)
    terms.total.backward()
    if cfg.optim.grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.optim.grad_clip)
    optimizer.step()
    loss_value = float(terms.total.detach())
    if not math.isfinite(loss_value):
        raise FloatingPointError(f"step {step + 1}: loss is {loss_value}; lower optim.lr or set optim.grad_clip")
    metrics = {"loss": loss_value, "joint": terms.joint.item(), "motor": terms.motor.item(),
               "smooth": terms.smooth.item(), "points": terms.points.item(), "alpha": alpha, "lr": lr}
    if terms.keypoint is not None:
        metrics["keypoint"] = terms.keypoint.item()
    if terms.chunk is not None:
        metrics["chunk"] = terms.chunk.item()
    return metrics


def _restore(cfg: TrainConfig, run_dir: Path, resume: str):
    """The checkpoint to continue from (None for a fresh run), after checking `resume` and that the
    saved config is the one asked for."""
    existing = ckpt_io.step_checkpoints(run_dir)
    if resume == "require" and not existing:
        raise ckpt_io.CheckpointError(f"{run_dir}: --resume given but the run folder holds no checkpoint")
    if resume == "never" and existing:
        raise ckpt_io.CheckpointError(f"{run_dir}: already holds checkpoints ({existing[-1].name}); choose another --out")
    restored = ckpt_io.load_checkpoint(existing[-1]) if existing and resume != "never" else None
    if restored is not None:
        saved = train_config_from_dict(restored.meta["train_config"], str(restored.path))
        diffs = _config_diff(saved, cfg, stage2_started=restored.step > saved.optim.steps,
                             stage3_started=restored.step > saved.optim.steps + saved.stage2.steps)
        if diffs:
            raise ConfigError(f"{run_dir}: cannot resume with a different config ({'; '.join(diffs)}); "
                              f"use another --out or the saved {run_dir / 'config.toml'}")
    return restored


def _device(cfg: TrainConfig) -> torch.device:
    """The training device and torch's threads (process-wide; train() is an application entry point)."""
    device = torch.device(cfg.run.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("run.device is 'cuda' but torch sees no CUDA device; pass --device cpu")
    if cfg.run.threads > 0:
        torch.set_num_threads(cfg.run.threads)
    return device


def _load_data(cfg: TrainConfig, data_dir: str | Path, restored, run_dir: Path, log):
    """Episodes resized once (uint8), the seeded split, the base pose in the configured frame, and the
    normalizer (fitted on the training episodes, or the restored one). Checks the data fits the config."""
    data = load_episodes(data_dir, cfg.model.image_height, cfg.model.image_width, log=log)
    train_idx, val_idx = split_indices(len(data), cfg.data.val_fraction, cfg.run.seed)
    # the base as the online policy sees it: odometry from each episode's first step, a pose or a velocity
    if cfg.data.target == "command":  # the commands, in the representation the states get next
        use_command_targets(data, cfg.data.base_frame, cfg.data.base_repr, data_dir)
    data.motor = model_motors(data.motor, cfg.data.base_frame, cfg.data.base_repr)
    normalizer = (restored.normalizer if restored is not None
                  else MotorNormalizer.fit([data.motor[i] for i in train_idx], base_frame=cfg.data.base_frame,
                                           base_repr=cfg.data.base_repr))
    for key in ("base_frame", "base_repr"):
        if getattr(normalizer, key) != getattr(cfg.data, key):
            raise ValueError(f"{run_dir}: the checkpoint's {key} is {getattr(normalizer, key)!r}, "
                             f"the config's {getattr(cfg.data, key)!r}")
    if cfg.stage2.object_weight > 0 and data.keypoints is None:
        raise ConfigError(f"[stage2] object_weight = {cfg.stage2.object_weight} needs keypoints_px in the episodes of "
                          f"{data_dir} (twin datasets collected since 2026-12-15); set it to 0 for this data")
    if cfg.optim.keypoint_weight > 0 and data.keypoints is None:
        raise ConfigError(f"optim.keypoint_weight = {cfg.optim.keypoint_weight} needs keypoints_px in the episodes of "
                          f"{data_dir} (twin datasets collected since 2026-12-15); set it to 0 for this data")
    return data, train_idx, val_idx, normalizer


def _model_and_optimizer(cfg: TrainConfig, device, restored, log) -> tuple[MSARNN, torch.optim.Optimizer, int]:
    """The seeded model (or the restored weights) and Adam (or its restored state); the step to start at."""
    model = build_model(cfg).to(device)
    model.set_bf16(cfg.run.bf16)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
    if restored is not None and restored.step >= cfg.optim.steps:  # stage 1 is over: its optimizer is not needed
        ckpt_io.load_weights(model, restored)
        log(f"resuming from {restored.path} (step {restored.step}; stage 1 complete)")
        start = restored.step
    else:
        start = ckpt_io.resume_into(restored, model, optimizer, log)
    if cfg.run.compile and start < cfg.optim.steps:  # stage 2 runs the encoder once, folded, uncompiled
        model.set_encoder_fn(torch.compile(model.encoder))
        log("torch.compile: the first step compiles the encoder (tens of seconds)")
    return model, optimizer, start


@restores_sigint  # the loop's Ctrl-C handler (StopAtCheckpoint) never outlives it
def train(cfg: TrainConfig, data_dir: str | Path, run_dir: str | Path, *, resume: str = "auto",
          on_step: StepCallback | None = None, log: Callable[[str], None] = print, quiet: bool = False,
          stage1: str | Path | None = None, stage1_other_data: bool = False) -> TrainResult:
    """Train per `cfg`. resume: "auto" (continue when the run holds a checkpoint), "require", "never".
    `log` gets the text lines (loss every log_every steps, validation, checkpoints); the progress bar
    (dataio.progress, on stderr; `quiet=True` hides it) shows steps, rate and ETA. `stage1`: a finished
    stage-1 checkpoint to start stage 2 from (a fresh run folder; `seed_from_stage1` gives the config).

    The story: restore (or not) → device → data → the run folder and its config.toml → model and
    optimizer → stage 1: steps of train_step, with logging, validation and checkpoints on their
    schedules → stage 2 (when [stage2] steps > 0): cache the frozen encoder's points, then steps of
    stage2_step on whole episodes, on the same schedules."""
    cfg = validate(cfg)
    run_dir = Path(run_dir)
    if stage1 is not None:
        seed_run_from_stage1(cfg, stage1, data_dir, run_dir, log, other_data=stage1_other_data)
    restored = _restore(cfg, run_dir, resume)
    if restored is None and (run_dir / "losses.csv").exists():  # said, not silent (issue 22)
        log(f"{run_dir} holds no checkpoint (a run stopped before its first one): starting again from step 0")
    device = _device(cfg)
    t0 = time.perf_counter()
    data, train_idx, val_idx, normalizer = _load_data(cfg, data_dir, restored, run_dir, log)
    data_fp = ckpt_io.check_resume_data(restored, data_dir, run_dir, [data.names[i] for i in train_idx],
                                        [data.names[i] for i in val_idx])  # the same data, or refused
    # the data and config are valid: only now does the run folder get written
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config_toml(cfg, run_dir / "config.toml")
    sampler = SequenceSampler(data, train_idx, normalizer, cfg.optim.batch_size, cfg.data.window, cfg.data, cfg.run.seed)
    log(f"{len(train_idx)} training / {len(val_idx)} validation episodes, "
        f"{sum(data.images[i].shape[0] for i in train_idx)} training steps of data; loading took {time.perf_counter() - t0:.1f} s")
    model, optimizer, start = _model_and_optimizer(cfg, device, restored, log)
    n_params = sum(p.numel() for p in model.parameters())
    s1 = cfg.optim.steps
    s2end = s1 + cfg.stage2.steps
    total = s2end + cfg.stage3.steps
    log(f"model {cfg.model.variant}: {n_params} parameters, input {cfg.model.image_height}×{cfg.model.image_width}, "
        f"N={cfg.model.num_points}; recipe {cfg.recipe}; stage 1: {s1} steps of batch {cfg.optim.batch_size} "
        f"(≈{sampler.epochs(s1):.0f} epochs)"
        + (f"; stage 2: {cfg.stage2.steps} updates of {cfg.stage2.batch_size} whole episodes" if cfg.stage2.steps else "")
        + (f"; stage 3: {cfg.stage3.steps} updates of the whole model" if cfg.stage3.steps else ""))
    data_info = {"dir": str(data_dir), "task": dataset_task(data_dir), "control_rate_hz": dataset_control_rate(data_dir),
                 "train_episodes": [data.names[i] for i in train_idx],
                 "val_episodes": [data.names[i] for i in val_idx], "fingerprint": data_fp}

    losses = LossLog(run_dir, start)
    bar = progress(total, "train", initial=min(start, total), unit="step", disable=quiet)
    log = functools.partial(log_above, log)  # text lines go above a live bar (on a terminal)
    train_metrics: dict = {}
    val_metrics: dict = {}
    last_saved = start if restored is not None else -1
    stages = StagesLog(run_dir)

    def log_train(done: int, metrics: dict, pace: "Pace", label: str) -> None:
        sec = pace.sec_per_step()
        losses.add({"step": done, "split": "train", **metrics, "sec_per_step": f"{sec:.4f}", "elapsed_s": pace.elapsed()})
        bar.set_postfix_str(f"{label}loss {metrics['loss']:.4g}", refresh=False)
        log(log_line(done, total, sec, metrics))

    def log_val(done: int, metrics: dict, alpha: float, lr: float, pace: "Pace") -> None:
        losses.add({"step": done, "split": "val", **metrics, "alpha": alpha, "lr": lr, "elapsed_s": pace.elapsed()})
        log(f"  val @ {done}: loss {metrics['loss']:.4g} motor MSE {metrics['motor']:.4g} L_p {metrics['points']:.3g}"
            + (f" L_o {metrics['object']:.3g}" if "object" in metrics else ""))
        losses.plot()

    def validate_whole(alpha: float) -> dict:
        """Stage 1's loss terms over the whole validation episodes (stages 1 and 3: images through the encoder)."""
        return evaluate(model, full_sequences(data, val_idx, normalizer, cfg.optim.batch_size), alpha,
                        cfg.optim.smooth_weight, device, cfg.optim.keypoint_weight, cfg.optim.chunk_weight)

    stage_ends = tuple(end for end, follows in ((s1, cfg.stage2.steps), (s2end, cfg.stage3.steps)) if follows)

    probe = None  # stage 2's object probe (msarnn.object_probe), when [stage2] object_weight > 0

    def save(done: int, opt, stage: int) -> None:
        extra = {PROBE_FILE: probe.state_dict()} if probe is not None and stage == 2 else None
        ckpt_io.save_checkpoint(ckpt_io.step_dir(run_dir, done), model, normalizer, step=done, train_config=cfg,
                                optimizer=opt, metrics={"train": train_metrics, "val": val_metrics, "stage": stage},
                                data=data_info, extra=extra)
        ckpt_io.prune_checkpoints(run_dir, cfg.run.keep_checkpoints, keep_steps=stage_ends)  # a stage's last survives

    # ---- stage 1: the whole model
    pace = Pace()
    stop = StopAtCheckpoint(log)  # Ctrl-C: finish the step, checkpoint, stop (msarnn.interrupts)
    model.train()
    for step in range(start, s1):
        train_metrics = train_step(model, optimizer, sampler.batch(step).to(device), step, cfg)
        done, last = step + 1, step + 1 == s1
        pace.step()
        if done % cfg.run.log_every == 0 or last:
            log_train(done, train_metrics, pace, "")
        bar.update(1)
        if val_idx and (done % cfg.run.val_every == 0 or last):
            val_metrics = validate_whole(train_metrics["alpha"])
            log_val(done, val_metrics, train_metrics["alpha"], train_metrics["lr"], pace)
        if done % cfg.run.checkpoint_every == 0 or last or stop.requested:
            save(done, optimizer, 1)
            last_saved = done
        if last:
            stages.record(1, steps=s1, wall_s=pace.total(), updates_this_session=pace.count, val=val_metrics)
        stop.stop_if_requested(f"stopped after step {done}; saved {ckpt_io.step_dir(run_dir, done)}")
        if on_step is not None:
            on_step(done, train_metrics)

    # ---- stage 2: the hierarchical LSTM alone, on cached points of whole episodes (msarnn.stage2)
    if s2end > max(start, s1):
        t_cache = time.perf_counter()
        cache = cache_points(model, data, train_idx, val_idx, cfg)
        log(f"stage 2: cached the frozen encoder's points of {len(cache.points)} episodes "
            f"({1 + cfg.stage2.copies} copies of each training episode) in {time.perf_counter() - t_cache:.1f} s")
        if cfg.stage2.approach_copies > 0 and data.self_mask is None:
            log(f"stage 2: {data_dir} holds no self_mask.npz, so the synthesised approaches shrink the robot's own "
                f"body with the scene (`scripts/drive_focus.py --self-mask DIR` writes one for a twin collection)")
        probe = make_probe(model, data, cfg)
        if probe is not None:
            probe.to(device)
        optimizer2 = stage2_optimizer(model, cfg, probe)
        k0 = max(start, s1) - s1
        if restored is not None and restored.step > s1:
            ckpt_io.load_optimizer_state(restored.path, optimizer2)
            if probe is not None:
                ckpt_io.load_extra(restored.path, PROBE_FILE, probe)
        points = PointSampler(cache, train_idx, normalizer, data, cfg)
        log(f"stage 2: updates {k0 + 1}..{cfg.stage2.steps} (≈{points.epochs(cfg.stage2.steps):.0f} epochs of whole "
            f"episodes), encoder frozen")
        pace = Pace()
        for k in range(k0, cfg.stage2.steps):
            train_metrics = stage2_step(model, optimizer2, points.batch(k).to(device), k, cfg, probe)
            done, last = s1 + k + 1, k + 1 == cfg.stage2.steps
            pace.step()
            if done % cfg.run.log_every == 0 or last:
                log_train(done, train_metrics, pace, "stage 2 ")
            bar.update(1)
            if val_idx and ((k + 1) % cfg.stage2.val_every == 0 or last):
                val_metrics = evaluate_cached(model, cache, val_idx, normalizer, data, cfg, probe,
                                              None if points.objects is None else points.objects[1])
                log_val(done, val_metrics, cfg.stage2.alpha, train_metrics["lr"], pace)
            if (k + 1) % cfg.stage2.checkpoint_every == 0 or last or stop.requested:
                save(done, optimizer2, 2)
                last_saved = done
            if last:
                stages.record(2, steps=cfg.stage2.steps, wall_s=pace.total(), updates_this_session=pace.count,
                              val=val_metrics, cache_s=round(time.perf_counter() - t_cache - pace.total(), 1))
            stop.stop_if_requested(f"stopped after step {done}; saved {ckpt_io.step_dir(run_dir, done)}")
            if on_step is not None:
                on_step(done, train_metrics)

    # ---- stage 3: the whole model again, fine-tuned on whole episodes at a small learning rate
    if total > max(start, s2end):
        model.train()
        model.set_bf16(cfg.run.bf16)  # the encoder trains again, in stage 1's precision (cache_points set stage 2's)
        optimizer3 = torch.optim.Adam(model.parameters(), lr=cfg.stage3.lr, weight_decay=cfg.optim.weight_decay)
        k0 = max(start, s2end) - s2end
        if restored is not None and restored.step > s2end:
            ckpt_io.load_optimizer_state(restored.path, optimizer3)
        sampler3 = SequenceSampler(data, train_idx, normalizer, cfg.stage3.batch_size, cfg.stage3.window, cfg.data,
                                   cfg.run.seed)
        alpha3 = alpha_at(s1 - 1, cfg.optim)  # stage 1's last α
        log(f"stage 3: updates {k0 + 1}..{cfg.stage3.steps} of the whole model on "
            f"{'whole episodes' if cfg.stage3.window == 0 else f'{cfg.stage3.window}-step windows'}, "
            f"batch {cfg.stage3.batch_size}, lr {cfg.stage3.lr:g}")
        pace = Pace()
        for k in range(k0, cfg.stage3.steps):
            done, last = s2end + k + 1, k + 1 == cfg.stage3.steps
            train_metrics = train_step(model, optimizer3, sampler3.batch(done - 1).to(device), done - 1, cfg,
                                       lr=lr3_at(k, cfg), alpha=alpha3)
            pace.step()
            if done % cfg.run.log_every == 0 or last:
                log_train(done, train_metrics, pace, "stage 3 ")
            bar.update(1)
            if val_idx and ((k + 1) % cfg.stage3.val_every == 0 or last):
                val_metrics = validate_whole(alpha3)
                log_val(done, val_metrics, alpha3, train_metrics["lr"], pace)
            if (k + 1) % cfg.stage3.checkpoint_every == 0 or last or stop.requested:
                save(done, optimizer3, 3)
                last_saved = done
            if last:
                stages.record(3, steps=cfg.stage3.steps, wall_s=pace.total(), updates_this_session=pace.count,
                              val=val_metrics)
            stop.stop_if_requested(f"stopped after step {done}; saved {ckpt_io.step_dir(run_dir, done)}")
            if on_step is not None:
                on_step(done, train_metrics)

    stop.close()

    bar.close()
    if last_saved < total:  # resumed a finished run, or steps lowered below the checkpoint
        final = ckpt_io.step_checkpoints(run_dir)[-1]
    else:
        final = ckpt_io.step_dir(run_dir, last_saved)
    if val_idx or train_metrics:
        losses.plot()
    log(f"done: {final} ({float(pace.elapsed()):.0f} s this session)")
    return TrainResult(run_dir=run_dir, checkpoint=final, steps=max(start, total), resumed_from=start,
                       train_metrics=train_metrics, val_metrics=val_metrics)
