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
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--command", required=True, help="the command line that reproduces the run")
    ap.add_argument("--notes", default="", help="extra text for the card (e.g. closed-loop results)")
    args = ap.parse_args()
    run = Path(args.run)
    ckpts = sorted((run / "checkpoints").glob("step_*"))
    if not ckpts:
        raise SystemExit(f"{run}: no checkpoints")
    src = ckpts[-1]
    meta = json.loads((src / "checkpoint.json").read_text())
    variant = meta["model"]["variant"]
    task = meta.get("task") or (meta.get("data") or {}).get("task") or run.name.split("-")[0]  # runs: <task>-<variant>
    meta["task"] = task  # runs from before checkpoints recorded it
    dst = ROOT / "checkpoints" / task / variant
    tmp = dst.with_name(dst.name + ".tmp")  # assemble beside, then swap: a kill never leaves half a checkpoint
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shutil.copy2(src / "model.safetensors", tmp / "model.safetensors")  # optimizer state stays in the run folder
    (tmp / "checkpoint.json").write_text(json.dumps(meta, indent=2))
    rows = list(csv.DictReader(open(run / "losses.csv")))
    val = [r for r in rows if r["split"] == "val"]
    train = [r for r in rows if r["split"] == "train"]
    wall = float(train[-1]["elapsed_s"]) if train else float("nan")
    config = (run / "config.toml").read_text()
    aug = (meta.get("train_config") or {}).get("data") or {}
    optim = (meta.get("train_config") or {}).get("optim") or {}
    data = meta.get("data") or {}
    n_eps = len(data.get("train_episodes", [])) + len(data.get("val_episodes", [])) or 54
    collect_json = Path(data.get("dir", "")) / "collect.json"
    placements = json.loads(collect_json.read_text()).get("placements", "fixed") if collect_json.exists() else "fixed"
    layout = ("the 3 taught starts crossed with the 3 taught object placements (6 each), each with the task's jitter"
              if placements == "taught" else "taught starts only, objects at their nominal place")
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
- **Data**: {n_eps} scripted-expert demonstrations of `{task}` (`msarnn collect --task {task} --episodes {n_eps} --seed 0`),
  nominal condition, {layout}; 10% of episodes held out for validation.
- **Base frame**: `{aug.get('base_frame', 'world')}` ({'odometry: the base pose relative to the episode start' if aug.get('base_frame') == 'start' else 'the twin world frame'}).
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
