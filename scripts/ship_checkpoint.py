#!/usr/bin/env python3
"""Copy a run's final checkpoint into checkpoints/<task>/<variant>/ with a model card.

    .venv/bin/python scripts/ship_checkpoint.py runs/take_kettle-msa --command "msarnn train ..."

The model card records the data, recipe (the run's resolved config.toml), steps, wall time, seed,
validation losses and the command that reproduces the run. The checkpoint folder is self-describing
(checkpoint.json: variant, image size, normalization), so `msarnn eval --policy checkpoints/...` works.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINES = {"act": "ACT", "act_ap": "ACT+AP", "dp": "Diffusion Policy"}
# wall minutes of MSARNN's shipped recipe (configs/train_cpu_look.toml, 1,000 steps) trained beside the
# baselines under the same load (runs/tk-scale216, 2026-12-15 16:46-17:09 UTC): the compute reference of a card
MSA_REFERENCE_MIN = 22.9
# what each baseline keeps from its published defaults and what this CPU forced us to reduce
# (msarnn/baselines/config.py holds the same table)
REDUCTIONS = {
    "act": """| | published (Zhao et al. 2023; LeRobot ACTConfig) | here |
|---|---|---|
| backbone | ResNet-18, widths 64-512, ImageNet weights, frozen BN | ResNet-18, widths 16-128 (÷4), random init, trained BN |
| stem | 7×7/2 conv + max-pool | 3×3/1 conv, no pool (32×64 input → 4×8 map per camera) |
| input | 480×640 per camera | 32×64 per eye (MSARNN's cpu recipe) |
| d_model / heads / feed-forward | 512 / 8 / 3200 | 128 / 8 / 256 |
| encoder / decoder / CVAE-encoder layers | 4 / 7 (LeRobot 1) / 4 | 4 / 1 / 4 |
| latent, chunk K, KL weight, L1 loss, dropout | 32, 100, 10, L1, 0.1 | unchanged |
| temporal ensembling | k = 0.01 | unchanged (one query per control step) |
| optimizer | AdamW lr 1e-5, wd 1e-4, batch 8, ~100k+ steps | AdamW lr 3e-4 (cosine, 50 warm-up), wd 1e-4, batch 8 |""",
    "dp": """| | published (Chi et al. 2023, CNN; LeRobot DiffusionConfig) | here |
|---|---|---|
| backbone | ResNet-18 with GroupNorm, spatial softmax (32 kp), random crop 84→76 | same, widths 16-128 (÷4), 3×3/1 stem without pool, crop 0.9 of 32×64 |
| U-Net down dims | (256, 512, 1024) (LeRobot 512-2048) | (32, 64, 128) |
| diffusion-step embedding, kernel, groups | 128 (paper 256), 5, 8 | 64, 5, 8 |
| obs horizon / predicted / executed | 2 / 16 / 8 | unchanged |
| training noise | DDPM, 100 steps, squaredcos_cap_v2, ε-prediction | unchanged |
| sampling | DDPM 100 (DDIM in the paper's real-world runs) | DDIM 10 steps, η = 0 |
| EMA of weights | power 0.75 | none |
| optimizer | AdamW lr 1e-4, wd 1e-6, batch 64, ~100k+ steps | AdamW lr 5e-4 (cosine, 50 warm-up), wd 1e-6, batch 16 |""",
}
REDUCTIONS["act_ap"] = REDUCTIONS["act"].replace(
    "| backbone | ResNet-18, widths 64-512, ImageNet weights, frozen BN | ResNet-18, widths 16-128 (÷4), random init, trained BN |\n"
    "| stem | 7×7/2 conv + max-pool | 3×3/1 conv, no pool (32×64 input → 4×8 map per camera) |\n",
    "| visual tokens | (paper, Table III) the attention points of a pre-trained MSA | the 6 + 6 points of the frozen "
    "MSA encoder of the shipped MSARNN msa checkpoint, one token each (Linear 2 → d_model + learned position) |\n")


# collect.json settings and their `msarnn collect` flags, with the defaults a flag is left out at
COLLECT_FLAGS = (("start_distance", "--start-distance", 0.5), ("start_jitter", "--start-jitter", 0.0),
                 ("horizon", "--horizon", 150), ("placements", "--placements", "taught"),
                 ("tempo", "--tempo", "fixed"), ("stop_jitter", "--stop-jitter", 0.0),
                 ("object_jitter", "--object-jitter", None))


def collect_settings(data_dir: str) -> dict:
    """DATA_DIR's collect.json ({} without one); a damaged one stops the script with its path."""
    path = Path(data_dir) / "collect.json"
    if not path.is_file():
        return {}
    try:
        settings = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SystemExit(f"{path}: not a readable collect.json ({e}); re-collect or remove it")
    if not isinstance(settings, dict):
        raise SystemExit(f"{path}: expected a JSON object of collection settings, got {type(settings).__name__}")
    return settings


def collect_command(task: str, n_eps: int, data_dir: str) -> str:
    """The `msarnn collect` line that made DATA_DIR (from its collect.json; the seed-0 default without one)."""
    settings = collect_settings(data_dir)
    parts = [f"msarnn collect --task {task} --episodes {n_eps} --seed {settings.get('seed', 0)}"]
    for key, flag, default in COLLECT_FLAGS:
        if key in settings and settings[key] != default:
            parts.append(f"{flag} {settings[key]}")
    return " ".join(parts)


def ship_baseline(run: Path, src: Path, meta: dict, command: str, notes: str, name: str | None,
                  ref: tuple[float, str]) -> None:
    """checkpoints/<task>/<variant>/ with a baseline model card (size, reductions, budget, validation);
    `ref`: (minutes, where from) of the MSARNN recipe its compute is compared with."""
    ref_min, ref_label = ref
    from safetensors import safe_open

    variant, task = meta["model"]["variant"], meta.get("task") or (meta.get("data") or {}).get("task")
    dst = ROOT / "checkpoints" / task / (name or variant)
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shutil.copy2(src / "model.safetensors", tmp / "model.safetensors")
    (tmp / "checkpoint.json").write_text(json.dumps(meta, indent=2))
    with safe_open(str(src / "model.safetensors"), framework="pt") as f:  # weights only, not BatchNorm statistics
        shapes = {k: f.get_slice(k).get_shape() for k in f.keys() if "running_" not in k and "num_batches" not in k}
    n_params = sum(math.prod(v) for v in shapes.values())
    msa_params = sum(math.prod(v) for k, v in shapes.items() if k.startswith("msa."))
    rows = list(csv.DictReader(open(run / "losses.csv")))
    train = [r for r in rows if r["split"] == "train"]
    val = [r for r in rows if r["split"] == "val"]
    tc = meta.get("train_config") or {}
    o, m = tc.get("optim", {}), tc.get("model", {})
    wall = float(train[-1]["elapsed_s"]) / 60 if train else float("nan")
    sec = [float(r["sec_per_step"]) for r in train if r.get("sec_per_step")]
    data = meta.get("data") or {}
    n_eps = len(data.get("train_episodes", [])) + len(data.get("val_episodes", []))
    vals = ", ".join(f"{k} {float(v):.4g}" for k, v in (val[-1] if val else {}).items()
                     if k not in ("step", "split", "lr", "sec_per_step", "elapsed_s") and v not in ("", None))
    runtime = (f"temporal ensembling of one {m.get('chunk_size')}-step chunk per control step (k = {m.get('temporal_ensemble_k')})"
               if variant != "dp" else
               f"DDIM with {m.get('num_inference_steps')} steps every {m.get('n_action_steps')} control steps "
               f"(observation horizon {m.get('n_obs_steps')}, {m.get('horizon')} actions predicted)")
    card = f"""# {BASELINES[variant]} ({variant}) — {task}

- **Checkpoint**: `{src.name}` of run `{run}` (step {meta.get('step')}), copied without optimizer state.
- **Model**: {n_params:,} parameters ({(tmp / 'model.safetensors').stat().st_size / 1e6:.1f} MB float32)"""
    card += (f", of which {msa_params:,} are the frozen MSA encoder copied from `{data.get('msa_checkpoint')}`" if msa_params else "")
    card += f""".
  Input: both eyes at {m.get('image_height')}×{m.get('image_width')} (resized from 128×256 with INTER_AREA, as MSARNN) and the 13-D
  motor vector, the base pose in the odometry frame (`{tc.get('data', {}).get('base_frame')}`). Output: the next motor targets
  R_(t+1...), z-scored with the normalization stored in checkpoint.json. Run time: {runtime}.
- **Data**: the {n_eps} demonstrations of `{data.get('dir')}` that MSARNN's checkpoint was trained on, the same seeded 10%
  validation split (seed {tc.get('run', {}).get('seed')}); no image augmentation{' except the random crop' if variant == 'dp' else ''}
  and no motor-input noise (the published recipes have none).
- **Training budget**: {o.get('steps')} steps of batch {o.get('batch_size')} (one time step each: its images, motor state and target chunk),
  {wall:.1f} min wall time on one thread of the 2-core CPU, shared with other jobs (median {sorted(sec)[len(sec) // 2] if sec else float('nan'):.2f} s/step).
  Against MSARNN's shipped recipe (1,000 optimizer steps of batch 4 × 50-step windows): {o.get('steps')} optimizer
  steps here; compute {wall:.1f} min against {ref_min:.1f} min for MSARNN's recipe
  (ratio {wall / ref_min:.2f}; {ref_label}).
- **Final validation** (fixed validation samples): {vals or 'n/a'}.
- **Reproduce**: `{command}`

{notes}

## Published defaults and what was reduced for this CPU

{REDUCTIONS[variant]}

## Resolved training config

```toml
{(run / 'config.toml').read_text().strip()}
```
"""
    (tmp / "MODEL_CARD.md").write_text(card)
    if dst.exists():
        shutil.rmtree(dst)
    tmp.rename(dst)
    print(f"shipped {src} -> {dst}")


def run_wall_s(run: Path) -> float:
    """Wall seconds of an MSARNN run: the sum of its stages' (stages.json: each stage's own clock, losses.csv
    restarts it), else the last training row of losses.csv."""
    stages_json = run / "stages.json"
    try:
        if stages_json.is_file():
            stages = json.loads(stages_json.read_text())
            return sum(float(st.get("wall_s_this_session", 0.0)) + float(st.get("cache_s", 0.0)) for st in stages.values())
        train = [r for r in csv.DictReader(open(run / "losses.csv")) if r["split"] == "train"]
        return float(train[-1]["elapsed_s"]) if train else float("nan")
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise SystemExit(f"{run}: its stages.json / losses.csv give no wall time ({type(e).__name__}: {e})") from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--command", required=True, help="the command line that reproduces the run")
    ap.add_argument("--notes", default="", help="extra text for the card (e.g. closed-loop results)")
    ap.add_argument("--name", default=None,
                    help="folder name under checkpoints/<task>/ (default: the variant, e.g. msa; "
                         "msa_distance for a documented option beside the default)")
    ap.add_argument("--msa-run", default=None,
                    help="baselines: the MSARNN run whose whole recipe's wall time the card compares with "
                         f"(default: runs/tk-scale216's {MSA_REFERENCE_MIN:g} min, trained beside the first baselines)")
    args = ap.parse_args()
    run = Path(args.run)
    if args.msa_run is not None and not ((Path(args.msa_run) / "stages.json").is_file() or (Path(args.msa_run) / "losses.csv").is_file()):
        raise SystemExit(f"--msa-run {args.msa_run}: not an MSARNN run folder (no stages.json or losses.csv)")
    ckpts = sorted((run / "checkpoints").glob("step_*"))
    if not ckpts:
        raise SystemExit(f"{run}: no checkpoints")
    src = ckpts[-1]
    meta = json.loads((src / "checkpoint.json").read_text())
    variant = meta["model"]["variant"]
    if variant in BASELINES:
        if args.msa_run is None:
            ref = (MSA_REFERENCE_MIN, '`runs/tk-scale216`, trained beside the first baselines under the same load; docs/results.md, "Baselines"')
        else:
            ref = (run_wall_s(Path(args.msa_run)) / 60, f"`{args.msa_run}`, the MSARNN run these baselines are compared with")
        return ship_baseline(run, src, meta, args.command, args.notes, args.name, ref)
    task = meta.get("task") or (meta.get("data") or {}).get("task") or run.name.split("-")[0]  # runs: <task>-<variant>
    meta["task"] = task  # runs from before checkpoints recorded it
    dst = ROOT / "checkpoints" / task / (args.name or variant)
    tmp = dst.with_name(dst.name + ".tmp")  # assemble beside, then swap: a kill never leaves half a checkpoint
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shutil.copy2(src / "model.safetensors", tmp / "model.safetensors")  # optimizer state stays in the run folder
    (tmp / "checkpoint.json").write_text(json.dumps(meta, indent=2))
    rows = list(csv.DictReader(open(run / "losses.csv")))
    val = [r for r in rows if r["split"] == "val"]
    train = [r for r in rows if r["split"] == "train"]
    wall = run_wall_s(run)
    config = (run / "config.toml").read_text()
    aug = (meta.get("train_config") or {}).get("data") or {}
    optim = (meta.get("train_config") or {}).get("optim") or {}
    data = meta.get("data") or {}
    n_eps = len(data.get("train_episodes", [])) + len(data.get("val_episodes", [])) or 54
    settings = collect_settings(data.get("dir", ""))
    placements = settings.get("placements", "fixed")
    layout = {"taught": "the 3 taught starts crossed with the 3 taught object placements (6 each), each with the task's jitter",
              "continuous": "the 3 taught starts, object offsets drawn uniformly in [-5, +5] cm, each with the task's jitter",
              "wide": ("starts drawn uniformly in [-15, +15] cm and object offsets, independently, in [-10, +10] cm "
                       "(`--placements wide`), each with the task's jitter"),
              }.get(placements, "taught starts only, objects at their nominal place")
    dagger_file = Path(data.get("dir", "")) / "dagger.json"
    if data.get("dir") and dagger_file.is_file():  # an aggregate of `msarnn dagger`: say what it holds
        names = [*data.get("train_episodes", []), *data.get("val_episodes", [])]
        from dataio.dataset import read_meta

        relabelled = sum(1 for n in names if read_meta(Path(data["dir"]) / n).get("source") == "dagger")
        try:
            takeover = json.loads(dagger_file.read_text()).get("takeover")
        except (OSError, json.JSONDecodeError):
            takeover = None
        n_eps -= relabelled
        layout += (f"; plus {relabelled} DAgger episodes of `msarnn dagger` (the learner drives, the expert takes over "
                   f"at a step in {takeover} and its actions from there are the targets; random starts and placements)")
    if float(settings.get("start_jitter", 0.0)) > 0:
        d, j = float(settings.get("start_distance", 0.5)), float(settings["start_jitter"])
        layout += f"; start distance drawn in [{d - j:.2f}, {d + j:.2f}] m per demonstration"
    if settings.get("object_jitter") is not None:
        layout += f"; each task object's (x, y) drawn in ±{float(settings['object_jitter']) * 100:.0f} cm (the scenario files' nominal: ±3 cm)"
    if settings.get("tempo", "fixed") != "fixed":
        layout += f"; tempo `{settings['tempo']}` (docs/datasets.md)"
    kw = float(optim.get("keypoint_weight", 0.0))
    kp_line = (f"- **Twin-only aid**: the keypoint term L_k (weight {kw:g}) tied the first attention points of each eye to\n"
               f"  the task's keypoints in the images (privileged twin data, `keypoints_px`; not the paper's loss, and not\n"
               f"  available from a real robot's demonstrations).\n" if kw > 0 else "")
    cw = float(optim.get("chunk_weight", 0.0))
    horizon = int(((meta.get("train_config") or {}).get("model") or {}).get("chunk_horizon", 0))
    if cw > 0:
        kp_line += (f"- **Action-chunk aid**: an auxiliary head predicted the next {horizon} targets from the motor LSTM's state\n"
                    f"  (L_c, weight {cw:g}; not the paper's loss). The policy acts on the next-step prediction only.\n")
    card = f"""# MSARNN ({variant}) — {task}

- **Checkpoint**: `{src.name}` of run `{run}` (step {meta.get('step')}), copied without optimizer state.
- **Data**: {n_eps} scripted-expert demonstrations of `{task}` (`{collect_command(task, n_eps, data.get('dir', ''))}`),
  nominal condition, {layout}; 10% of episodes held out for validation.
- **Base frame**: `{aug.get('base_frame', 'world')}` ({'odometry: the base pose relative to the episode start' if aug.get('base_frame') == 'start' else 'the twin world frame'}); base as a `{aug.get('base_repr', 'pose')}`{' (the per-step displacement in the robot frame, docs/model.md)' if aug.get('base_repr') == 'velocity' else ''}.
- **Motor target**: `{aug.get('target', 'state')}` ({'trained towards the commands the demonstrator sent, not the states reached: docs/model.md §4, "Motor targets"' if aug.get('target') == 'command' else 'the next observed state, as the paper'}).
{kp_line}
- **Training**: {len(train) and train[-1]['step']} steps, {wall / 60:.1f} min wall time on the 2-core development CPU
  (shared with other jobs), seed {meta.get('train_config', {}).get('run', {}).get('seed', 'see config')}.
- **Final validation**: {('loss %.4g, motor MSE %.4g, L_p %.4g' % (float(val[-1]['loss']), float(val[-1]['motor']), float(val[-1]['points']))) if val else 'n/a'}
- **Augmentation**: per-sequence colour jitter (brightness/contrast/colour, identical for both eyes and over time) and
  Gaussian noise on the motor inputs (σ {aug.get('motor_noise', 0)} per step, σ {aug.get('motor_offset_noise', 0.0)} per-sequence offset;
  normalized units, targets clean), as in the config below.
- **Reproduce**: `{args.command}`

{args.notes}

## Resolved training config

```toml
{config.strip()}
```
"""
    (tmp / "MODEL_CARD.md").write_text(card)
    if dst.exists():
        old = dst.with_name(dst.name + ".old")
        shutil.rmtree(old, ignore_errors=True)
        dst.rename(old)
        tmp.rename(dst)
        shutil.rmtree(old)
    else:
        tmp.rename(dst)
    print(f"shipped {src} -> {dst}")


if __name__ == "__main__":
    main()
