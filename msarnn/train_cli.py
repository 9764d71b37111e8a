"""`msarnn train` on the command line: its options, the config they resolve to, and the handler
(msarnn.train trains; the baselines' runs go to msarnn.baselines.train)."""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import torch

from msarnn import checkpoint as ckpt_io
from msarnn.config import (MOTOR_TARGETS, RECIPES, ConfigError, TrainConfig, apply_overrides, resolve_config,
                           validate)
from msarnn.config_io import train_config_from_dict
from msarnn.staged_run import seed_config_from_stage1
from msarnn.train import train

EPILOG = """example:
  msarnn train --data data/take_kettle --out runs/kettle_msa --recipe cpu
  msarnn train --data data/take_kettle --out runs/kettle_sa --recipe cpu --variant sa
  msarnn train --data data/take_kettle --out runs/kettle_msa        # resumes runs/kettle_msa
  msarnn train --data data/take_kettle --out runs/kettle_act --variant act     # baselines: act, act_ap, dp

recipes: paper (the paper's Table I: Adam lr 1e-4, wd 1e-5, batch 4, 50K steps, 128x256; for a GPU)
         cpu   (32x64 input, strides 1,2,2, 50-step windows, lr 3e-3 cosine, motor-input noise,
                colour jitter, bf16, torch.compile, odometry frame, 1 thread, 2400 steps)
The default recipe is paper when CUDA is available, else cpu. See docs/model.md.
"""


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register `train` on an argparse subparsers object; the handler is set as `func`."""
    p = subparsers.add_parser("train", help="train MSARNN on demonstration episodes",
                              description="Train the stereo MSARNN policy (or an ablation) on episode_*.npz files.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, metavar="DIR",
                   help="folder of episode_*.npz files, or a LeRobot v3.0 dataset (msarnn export-dataset)")
    p.add_argument("--out", required=True, metavar="RUN", help="run folder (created; resumed when it holds a checkpoint)")
    p.add_argument("--config", metavar="FILE", help="TOML config overriding the recipe (see configs/)")
    p.add_argument("--recipe", choices=list(RECIPES), help="named recipe (default: paper with CUDA, else cpu)")
    p.add_argument("--variant", choices=["msa", "sa", "mono", "act", "act_ap", "dp"],
                   help="model variant (default: the recipe's, msa); act, act_ap, dp: the baselines (msarnn.baselines)")
    p.add_argument("--msa-checkpoint", metavar="CKPT",
                   help="act_ap only: the trained MSARNN msa checkpoint whose frozen encoder gives the attention points")
    p.add_argument("--device", choices=["cpu", "cuda"], help="default: the recipe's")
    p.add_argument("--steps", type=int, help="total optimizer steps")
    p.add_argument("--seed", type=int, help="seed for initialization, split, batch order and augmentation")
    p.add_argument("--val-fraction", type=float, help="share of episodes held out for validation")
    p.add_argument("--threads", type=int, help="torch CPU threads (0: torch default)")
    p.add_argument("--base-repr", choices=["pose", "velocity"],
                   help="the base x, y, yaw as a pose or a per-step velocity (data.base_repr; docs/model.md)")
    p.add_argument("--target", choices=list(MOTOR_TARGETS),
                   help="what the motor output is trained towards: the next observed state or the command sent "
                        "(data.target; docs/model.md §4)")
    p.add_argument("--stage2-steps", type=int, metavar="N", help="updates of stage 2 (0: none; msarnn.stage2)")
    p.add_argument("--stage3-steps", type=int, metavar="N",
                   help="updates of stage 3, the whole model fine-tuned after stage 2 (0: none, the default; "
                        "a finished staged run resumed with N > 0 continues into it)")
    p.add_argument("--stage1", metavar="CKPT",
                   help="start a fresh RUN at stage 2 from this finished stage-1 checkpoint (its config and split; "
                        "the [stage2] section from --recipe/--config)")
    p.add_argument("--stage1-other-data", action="store_true",
                   help="with --stage1: the checkpoint may have been trained on other demonstrations of the same task "
                        "(its normalizer is kept; recorded in stages.json)")
    p.add_argument("--resume", action="store_true", help="require an existing checkpoint in RUN to continue from")
    p.set_defaults(func=cli_main)
    return p


def config_from_args(args) -> TrainConfig:
    overrides = {"model.variant": args.variant, "run.device": args.device, "optim.steps": args.steps,
                 "run.seed": args.seed, "data.val_fraction": args.val_fraction, "run.threads": args.threads,
                 "stage2.steps": getattr(args, "stage2_steps", None),
                 "stage3.steps": getattr(args, "stage3_steps", None), "data.base_repr": getattr(args, "base_repr", None),
                 "data.target": getattr(args, "target", None)}
    existing = ckpt_io.step_checkpoints(args.out)
    if existing and args.config is None and args.recipe is None:
        # Resuming without a config: continue the saved one, applying only what was given explicitly.
        saved = ckpt_io.load_checkpoint(existing[-1])
        cfg = train_config_from_dict(saved.meta["train_config"], str(saved.path))
        return validate(apply_overrides(cfg, overrides))
    default = "paper" if torch.cuda.is_available() else "cpu"
    cfg = resolve_config(args.recipe, args.config, overrides, default_recipe=default)
    if args.device is None and cfg.run.device == "cuda" and not torch.cuda.is_available():
        print("[msarnn train] no CUDA device: running the recipe on the CPU (expect it to be slow)", file=sys.stderr)
        cfg = replace(cfg, run=replace(cfg.run, device="cpu"))
    return cfg


def is_baseline_run(args) -> bool:
    """A baseline's run: --variant names one, the config file's `variant` does, or --out holds its checkpoints."""
    from msarnn.baselines import BASELINE_VARIANTS
    from msarnn.config import load_toml

    if args.variant is not None:
        return args.variant in BASELINE_VARIANTS
    if args.config is not None:
        return load_toml(args.config).get("variant") in BASELINE_VARIANTS
    existing = ckpt_io.step_checkpoints(args.out)
    return bool(existing) and ckpt_io.load_checkpoint(existing[-1]).meta.get("variant") in BASELINE_VARIANTS


def cli_main(args) -> int:
    if is_baseline_run(args):
        from msarnn.baselines.train import cli_main as baseline_main

        return baseline_main(args)
    if getattr(args, "msa_checkpoint", None):
        raise ConfigError("--msa-checkpoint is for --variant act_ap only")
    cfg = config_from_args(args)
    stage1 = getattr(args, "stage1", None)
    if stage1 is not None:
        if args.resume:
            raise ConfigError("--stage1 starts a fresh run folder; --resume continues one: give one of them")
        asked = cfg
        cfg = seed_config_from_stage1(cfg, stage1)
        if args.seed is not None and args.seed != cfg.run.seed:
            raise ConfigError(f"--seed {args.seed} with --stage1 {stage1}: stage 2 continues that run, whose seed "
                              f"{cfg.run.seed} set its train/validation split and every draw; leave --seed out (or "
                              f"give {cfg.run.seed}); another seed is another stage 1")
    log = lambda msg: print(f"[msarnn train] {msg}", flush=True)  # noqa: E731
    if stage1 is not None:
        taken = [f"{k} = {getattr(cfg.data, k)!r} (asked {getattr(asked.data, k)!r})" for k in vars(cfg.data)
                 if getattr(cfg.data, k) != getattr(asked.data, k)]
        if taken:
            log("--stage1: [data] as stage 1 trained, not as --config says: " + "; ".join(taken))
    other = bool(getattr(args, "stage1_other_data", False))
    if other and stage1 is None:
        raise ConfigError("--stage1-other-data goes with --stage1 CKPT")
    result = train(cfg, args.data, args.out, resume="require" if args.resume else "auto", log=log, stage1=stage1,
                   stage1_other_data=other)
    if result.val_metrics:
        log(f"final val: loss {result.val_metrics['loss']:.4g}, motor MSE {result.val_metrics['motor']:.4g}")
    return 0
