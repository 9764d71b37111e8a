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
    card = f"""# MSARNN ({variant}) — {task}

- **Checkpoint**: `{src.name}` of run `{run}` (step {meta.get('step')}), copied without optimizer state.
- **Data**: 54 scripted-expert demonstrations of `{task}` (`msarnn collect --task {task} --episodes 54 --seed 0`),
  nominal condition, taught starts only; 10% of episodes held out for validation.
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
