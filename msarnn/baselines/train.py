"""`msarnn train --variant act|act_ap|dp`: fit a baseline to demonstration episodes.

    msarnn train --data /work/main/data/v2/take_kettle --out runs/tk-act --variant act
    msarnn train --data ... --out runs/tk-act-ap --variant act_ap --msa-checkpoint checkpoints/take_kettle/msa
    msarnn train --data ... --out runs/tk-dp --variant dp --steps 1000 --threads 1
    msarnn train --data ... --out runs/tk-dp          # again: resumes from the newest checkpoint

The run folder is MSARNN's: config.toml (the resolved config), losses.csv, checkpoints/step_*/ in
msarnn.checkpoint's format with the normalization inside (the variant names the model class).

The loop, top to bottom (`train`): config and run folder → episodes resized once, split, odometry
frame, normalizer fitted on the training episodes → (act_ap) the frozen MSA encoder from the MSARNN
checkpoint and every frame's attention points, computed once → model and AdamW, restored from the
newest checkpoint → per step: lr, a batch that is a pure function of (seed, step), the loss, backward,
clipping, AdamW → log, validate, checkpoint. Each step runs under a torch RNG forked and seeded with
(seed, step) (dropout, the CVAE's ε, the diffusion noise and crops), so a resumed run repeats the
uninterrupted one.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

import torch

from msarnn import checkpoint as ckpt_io
from msarnn.baselines import build_model
from msarnn.baselines.act import act_loss
from msarnn.baselines.config import (BaselineTrainConfig, baseline_config_from_dict, save_baseline_config_toml,
                                     validate)
from msarnn.baselines.data import ChunkSampler, fixed_batches
from msarnn.config import ConfigError
from msarnn.config_io import config_to_dict
from msarnn.data import MotorNormalizer, load_episodes, model_motors, split_indices
from msarnn.interrupts import StopAtCheckpoint, restores_sigint
from msarnn.losslog import CsvLog
from msarnn.train import lr_at  # one schedule for both trainers (it reads only cfg.optim)

RESUMABLE_CHANGES = {"optim.steps", "run.device", "run.threads", "run.log_every", "run.val_every",
                     "run.checkpoint_every", "run.keep_checkpoints"}
CSV_FIELDS = ["step", "split", "loss", "l1", "kl", "mse", "sample_mse", "lr", "sec_per_step", "elapsed_s"]
VAL_BATCHES = 8


def _step_seed(seed: int, step: int) -> int:
    return (seed * 1_000_003 + step * 7919 + 12345) % (2**63 - 1)


def with_msa_architecture(cfg: BaselineTrainConfig) -> tuple[BaselineTrainConfig, dict]:
    """act_ap: copy the MSA encoder's architecture from data.msa_checkpoint into [model]; returns its weights."""
    if not cfg.data.msa_checkpoint:
        raise ConfigError("act_ap needs [data] msa_checkpoint (--msa-checkpoint): a trained MSARNN msa checkpoint")
    src = ckpt_io.load_checkpoint(cfg.data.msa_checkpoint, expect_variant="msa")
    m = src.model_config
    bf16 = bool(((src.meta.get("train_config") or {}).get("run") or {}).get("bf16", False))
    model = replace(cfg.model, image_height=m.image_height, image_width=m.image_width, num_points=m.num_points,
                    ap_channels=tuple(m.channels), ap_strides=tuple(m.strides), ap_padding=m.padding,
                    ap_temperature=m.temperature, ap_bf16=bf16, motor_dim=m.motor_dim)
    return validate(replace(cfg, model=model)), src.state_dict


@torch.no_grad()
def precompute_points(model, images: list[torch.Tensor], chunk: int = 512) -> list[torch.Tensor]:
    """act_ap: images[e] (T, 2, 3, H, W) uint8 → points[e] (T, 2N, 2) from the frozen MSA."""
    out = []
    for imgs in images:
        parts = []
        for s in range(0, imgs.shape[0], chunk):
            x = imgs[s:s + chunk].float().div_(255.0)
            parts.append(model.attention_points(x[:, 0], x[:, 1]))
        out.append(torch.cat(parts))
    return out


def batch_loss(model, cfg: BaselineTrainConfig, b, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """The training loss of one ChunkBatch."""
    if cfg.model.variant == "dp":
        return model.loss(b.left, b.right, b.state, b.actions, generator=generator)
    points = None if b.points is None else b.points[:, -1]
    out = model(b.left[:, -1], b.right[:, -1], b.state[:, -1], b.actions, b.is_pad, points=points, generator=generator)
    return act_loss(out, b.actions, b.is_pad, cfg.model.kl_weight)


@torch.no_grad()
def evaluate(model, cfg: BaselineTrainConfig, batches, device, seed: int) -> dict[str, float]:
    """Validation: the training loss (fixed noise) and the run-time prediction's error on the targets
    (ACT: L1 of the z = 0 chunk; DP: MSE of the DDIM sample's executed actions)."""
    was = model.training
    model.eval()
    sums: dict[str, float] = {}
    n = 0
    g = torch.Generator().manual_seed(seed)
    for b in batches:
        b = b.to(device)
        terms = {k: float(v) for k, v in batch_loss(model, cfg, b, g).items()}
        if cfg.model.variant == "dp":
            m = cfg.model
            pred = model.sample(b.left, b.right, b.state, generator=g)
            lo = m.n_obs_steps - 1
            terms["sample_mse"] = float(((pred - b.actions)[:, lo:lo + m.n_action_steps] ** 2).mean())
        else:
            points = None if b.points is None else b.points[:, -1]
            pred = model.predict(b.left[:, -1], b.right[:, -1], b.state[:, -1], points=points)
            valid = (~b.is_pad).unsqueeze(-1).float()
            terms["l1"] = float(((pred - b.actions).abs() * valid).sum() / (valid.sum() * pred.shape[-1]))
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + v
        n += 1
    model.train(was)
    return {("loss" if k == "total" else k): v / max(n, 1) for k, v in sums.items()}


def _config_diff(a: BaselineTrainConfig, b: BaselineTrainConfig) -> list[str]:
    da, db = config_to_dict(a), config_to_dict(b)
    return [f"{s}.{k}: checkpoint {da[s][k]!r}, now {db[s][k]!r}" for s in ("model", "data", "optim", "run")
            for k in da[s] if da[s][k] != db[s].get(k) and f"{s}.{k}" not in RESUMABLE_CHANGES]


@restores_sigint  # the loop's Ctrl-C handler (StopAtCheckpoint) never outlives it
def train(cfg: BaselineTrainConfig, data_dir: str | Path, run_dir: str | Path, *, resume: str = "auto",
          log: Callable[[str], None] = print) -> Path:
    """Train per `cfg`; returns the final checkpoint folder. resume: "auto" | "require" | "never"."""
    cfg = validate(cfg)
    run_dir = Path(run_dir)
    msa_state = None
    if cfg.model.variant == "act_ap":
        cfg, msa_state = with_msa_architecture(cfg)
    existing = ckpt_io.step_checkpoints(run_dir)
    if resume == "require" and not existing:
        raise ckpt_io.CheckpointError(f"{run_dir}: --resume given but the run folder holds no checkpoint")
    if resume == "never" and existing:
        raise ckpt_io.CheckpointError(f"{run_dir}: already holds checkpoints ({existing[-1].name}); choose another --out")
    restored = ckpt_io.load_checkpoint(existing[-1]) if existing else None
    if restored is not None:
        diffs = _config_diff(baseline_config_from_dict(restored.meta["train_config"], str(restored.path)), cfg)
        if diffs:
            raise ConfigError(f"{run_dir}: cannot resume with a different config ({'; '.join(diffs)})")
    if cfg.run.threads > 0:
        torch.set_num_threads(cfg.run.threads)
    device = torch.device(cfg.run.device)
    m = cfg.model

    t0 = time.perf_counter()
    data = load_episodes(data_dir, m.image_height, m.image_width, log=log)
    train_idx, val_idx = split_indices(len(data), cfg.data.val_fraction, cfg.run.seed)
    data.motor = model_motors(data.motor, cfg.data.base_frame)  # the base as the online policy sees it
    normalizer = (restored.normalizer if restored is not None
                  else MotorNormalizer.fit([data.motor[i] for i in train_idx], base_frame=cfg.data.base_frame))

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.run.seed)
        model = build_model(m)
    if msa_state is not None:
        model.load_msa_encoder(msa_state)
    model.set_bf16(cfg.run.bf16)
    model.to(device)
    optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=cfg.optim.lr,
                                  betas=tuple(cfg.optim.betas), weight_decay=cfg.optim.weight_decay)
    start = ckpt_io.resume_into(restored, model, optimizer, log)

    points = None
    if m.variant == "act_ap":
        model.eval()
        points = dict(enumerate(precompute_points(model, data.images)))
        log(f"attention points of {sum(v.shape[0] for v in points.values())} frames from {cfg.data.msa_checkpoint}")
    if m.variant == "dp":
        n_obs, horizon, offset = m.n_obs_steps, m.horizon, 1 - m.n_obs_steps
    else:
        n_obs, horizon, offset = 1, m.chunk_size, 0
    sampler = ChunkSampler(data, train_idx, normalizer, cfg.optim.batch_size, n_obs, horizon, offset,
                           cfg.run.seed, points)
    val_sampler = ChunkSampler(data, val_idx, normalizer, cfg.optim.batch_size, n_obs, horizon, offset,
                               cfg.run.seed, points) if val_idx else None
    run_dir.mkdir(parents=True, exist_ok=True)
    save_baseline_config_toml(cfg, run_dir / "config.toml")
    n_params = sum(p.numel() for p in model.parameters())
    n_train = sum(p.numel() for p in model.parameters() if p.requires_grad)
    log(f"{m.variant}: {n_params} parameters ({n_train} trained), input {m.image_height}×{m.image_width}; "
        f"{len(train_idx)} training / {len(val_idx)} validation episodes, {len(sampler)} samples; "
        f"{cfg.optim.steps} steps of batch {cfg.optim.batch_size} (≈{sampler.epochs(cfg.optim.steps):.1f} epochs); "
        f"loading took {time.perf_counter() - t0:.1f} s")
    from msarnn.data import dataset_task

    data_info = {"dir": str(data_dir), "task": dataset_task(data_dir),
                 "train_episodes": [data.names[i] for i in train_idx], "val_episodes": [data.names[i] for i in val_idx],
                 "msa_checkpoint": cfg.data.msa_checkpoint or None}
    data_info["fingerprint"] = ckpt_io.check_resume_data(restored, data_dir, run_dir, data_info["train_episodes"],
                                                         data_info["val_episodes"])
    stop = StopAtCheckpoint(log)  # Ctrl-C: finish the step, checkpoint, stop (msarnn.interrupts)
    losses = CsvLog(run_dir / "losses.csv", CSV_FIELDS, start, float_format=".6g")
    train_metrics: dict = {}
    val_metrics: dict = {}
    t_run = t_win = time.perf_counter()
    n_win = 0
    last_saved = start if restored is not None else -1
    model.train()
    for step in range(start, cfg.optim.steps):
        lr = lr_at(step, cfg)
        for group in optimizer.param_groups:
            group["lr"] = lr
        batch = sampler.batch(step).to(device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(_step_seed(cfg.run.seed, step))
            g = torch.Generator().manual_seed(_step_seed(cfg.run.seed, step) + 1)
            terms = batch_loss(model, cfg, batch, g)
            optimizer.zero_grad(set_to_none=True)
            terms["total"].backward()
        if cfg.optim.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.optim.grad_clip)
        optimizer.step()
        done, n_win = step + 1, n_win + 1
        train_metrics = {("loss" if k == "total" else k): float(v.detach()) for k, v in terms.items()}
        if not math.isfinite(train_metrics["loss"]):
            raise FloatingPointError(f"step {done}: loss is {train_metrics['loss']}; lower optim.lr")
        if done % cfg.run.log_every == 0 or done == cfg.optim.steps:
            sec = (time.perf_counter() - t_win) / n_win
            t_win, n_win = time.perf_counter(), 0
            losses.add({"step": done, "split": "train", **train_metrics, "lr": lr, "sec_per_step": f"{sec:.4f}",
                        "elapsed_s": f"{time.perf_counter() - t_run:.1f}"})
            log(f"step {done:>6}/{cfg.optim.steps} {sec:5.2f} s/step | " +
                " ".join(f"{k} {v:.4g}" for k, v in train_metrics.items()) + f" lr {lr:.2g}")
        if val_sampler is not None and (done % cfg.run.val_every == 0 or done == cfg.optim.steps):
            val_metrics = evaluate(model, cfg, fixed_batches(val_sampler, VAL_BATCHES, cfg.optim.batch_size),
                                   device, cfg.run.seed)
            losses.add({"step": done, "split": "val", **val_metrics, "lr": lr,
                        "elapsed_s": f"{time.perf_counter() - t_run:.1f}"})
            log(f"  val @ {done}: " + " ".join(f"{k} {v:.4g}" for k, v in val_metrics.items()))
        if done % cfg.run.checkpoint_every == 0 or done == cfg.optim.steps or stop.requested:
            ckpt_io.save_checkpoint(ckpt_io.step_dir(run_dir, done), model, normalizer, step=done, train_config=cfg,
                                    optimizer=optimizer, metrics={"train": train_metrics, "val": val_metrics,
                                                                  "elapsed_s": round(time.perf_counter() - t_run, 1)},
                                    data=data_info)
            ckpt_io.prune_checkpoints(run_dir, cfg.run.keep_checkpoints)
            last_saved = done
        stop.stop_if_requested(f"stopped after step {done}; saved {ckpt_io.step_dir(run_dir, done)}")
    stop.close()
    final = ckpt_io.step_dir(run_dir, last_saved) if last_saved >= cfg.optim.steps else ckpt_io.step_checkpoints(run_dir)[-1]
    log(f"done: {final} ({time.perf_counter() - t_run:.0f} s this session)")
    return final


def cli_main(args) -> int:
    """The `msarnn train` handler for baseline variants (msarnn.train_cli.cli_main dispatches here)."""
    overrides = {"optim.steps": args.steps, "run.seed": args.seed, "data.val_fraction": args.val_fraction,
                 "run.threads": args.threads, "run.device": args.device,
                 "data.msa_checkpoint": getattr(args, "msa_checkpoint", None)}
    existing = ckpt_io.step_checkpoints(args.out)
    if existing and args.config is None:
        from msarnn.baselines.config import apply_dict

        saved = ckpt_io.load_checkpoint(existing[-1])
        cfg = baseline_config_from_dict(saved.meta["train_config"], str(saved.path))
        nested: dict = {}
        for dotted, value in overrides.items():
            if value is not None:
                sec, _, key = dotted.partition(".")
                nested.setdefault(sec, {})[key] = value
        cfg = validate(apply_dict(cfg, nested, "command line"))
    else:
        from msarnn.baselines.config import resolve_baseline_config

        cfg = resolve_baseline_config(args.variant, args.config, overrides)
    log = lambda msg: print(f"[msarnn train {cfg.model.variant}] {msg}", flush=True)  # noqa: E731
    train(cfg, args.data, args.out, resume="require" if args.resume else "auto", log=log)
    return 0
