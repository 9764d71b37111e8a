#!/usr/bin/env python3
"""Stack a few frames of an evaluation video (attention points drawn by `msarnn eval --video`) into one image.

    .venv/bin/msarnn eval --policy checkpoints/take_kettle/msa --scenario scenarios/take_kettle/nominal.toml \\
        --episodes 1 --video --out runs/stills-take_kettle
    .venv/bin/python scripts/attention_stills.py runs/stills-take_kettle/videos/*.mp4 --steps 5 60 110 \\
        --out docs/results/take_kettle_attention.jpg
"""
from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("video", type=Path)
    ap.add_argument("--steps", type=int, nargs="+", default=[5, 60, 110])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    cap = cv2.VideoCapture(str(args.video))
    frames, i = {}, 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        if i in args.steps:
            frames[i] = frame
        i += 1
    missing = [s for s in args.steps if s not in frames]
    if missing:
        raise SystemExit(f"{args.video}: has {i} frames; steps {missing} not found")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), np.concatenate([frames[s] for s in args.steps], axis=0), [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"wrote {args.out} (steps {args.steps} of {args.video})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
