"""Online policy step latency: stereo 128×256 observations, batch 1, one CPU thread.

    .venv/bin/python benchmarks/bench_policy.py               # the standard table
    .venv/bin/python benchmarks/bench_policy.py --steps 500   # more samples
    .venv/bin/python benchmarks/bench_policy.py --checkpoint runs/x   # a trained checkpoint as well

Each row times `MSARNNPolicy.step(obs)` end to end — resize both 128×256 camera images to the
model's input size (cv2 INTER_AREA), scale, z-score the motor vector, encoder + hierarchical LSTM
step, de-normalize — after warm-up steps, and prints the median and 99th percentile. Weights are
random (latency does not depend on their values), so the rows need no training run. Target: median
≤ 8 ms (the paper reports 33.3 ms ± 12.1 on an i7-1360P laptop CPU).
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from msarnn.config import ModelConfig, cpu_recipe  # noqa: E402
from msarnn.data import MotorNormalizer  # noqa: E402
from msarnn.model import MSARNN  # noqa: E402
from msarnn.policy import MSARNNPolicy  # noqa: E402
from robot_hal.interface import Observation  # noqa: E402

S122 = {"strides": (1, 2, 2)}
ROWS = [
    # (label, model config changes from ModelConfig() = the paper recipe's model, bf16)
    ("paper model 128x256 fp32", {}, False),
    ("paper model 128x256 bf16", {}, True),
    ("sa 128x256 fp32", {"variant": "sa"}, False),
    ("mono 128x256 fp32", {"variant": "mono"}, False),
    ("128x256 ch 8/16/16 bf16", {"channels": (8, 16, 16)}, True),
    ("128x256 strides 1,2,2 fp32", S122, False),
    ("128x256 strides 1,2,2 bf16", S122, True),
    ("64x128 strides 1,2,2 fp32", {**S122, "image_height": 64, "image_width": 128}, False),
    ("64x128 strides 1,2,2 bf16", {**S122, "image_height": 64, "image_width": 128}, True),
    ("32x64 strides 1,1,1 bf16", {"image_height": 32, "image_width": 64}, True),
    ("cpu recipe model fp32", "cpu", False),
    ("cpu recipe model bf16 (its default)", "cpu", True),
    ("cpu recipe sa bf16", ("cpu", {"variant": "sa"}), True),
    ("cpu recipe mono bf16", ("cpu", {"variant": "mono"}), True),
]


def model_config(changes) -> ModelConfig:
    if changes == "cpu":
        return cpu_recipe().model
    if isinstance(changes, tuple):
        return replace(cpu_recipe().model, **changes[1])
    return replace(ModelConfig(), **changes)


def observations(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield Observation(left=rng.integers(0, 256, (128, 256, 3), dtype=np.uint8),
                          right=rng.integers(0, 256, (128, 256, 3), dtype=np.uint8),
                          arm_position=rng.normal(size=9) * 0.1, arm_velocity=np.zeros(9),
                          base=rng.normal(size=4) * 0.1, base_velocity=np.zeros(4), timestamp=0.0)


def time_policy(policy: MSARNNPolicy, steps: int, warmup: int) -> np.ndarray:
    obs = list(observations(16))
    policy.reset()
    for i in range(warmup):
        policy.step(obs[i % len(obs)])
    times = np.empty(steps)
    for i in range(steps):
        if i % 150 == 0:
            policy.reset()  # episodes of 150 steps, as in the loop
        t0 = time.perf_counter()
        policy.step(obs[i % len(obs)])
        times[i] = time.perf_counter() - t0
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--checkpoint", help="also time this trained checkpoint")
    ap.add_argument("--only", help="substring filter on the row labels")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread, batch 1, stereo 128x256 input, "
          f"{args.steps} timed steps after {args.warmup} warm-up")
    print(f"{'configuration':<36} {'median ms':>9} {'p99 ms':>8} {'mean ms':>8}")
    rows = [r for r in ROWS if not args.only or args.only in r[0]]
    for label, changes, bf16 in rows:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(0)
            model = MSARNN(model_config(changes))
        policy = MSARNNPolicy(model, norm, bf16=bf16)
        t = time_policy(policy, args.steps, args.warmup) * 1e3
        print(f"{label:<36} {np.median(t):9.2f} {np.percentile(t, 99):8.2f} {t.mean():8.2f}", flush=True)
    if args.checkpoint:
        policy = MSARNNPolicy.from_checkpoint(args.checkpoint, threads=1)
        t = time_policy(policy, args.steps, args.warmup) * 1e3
        c = policy.config
        label = f"{c.variant} {c.image_height}x{c.image_width} checkpoint"
        print(f"{label:<36} {np.median(t):9.2f} {np.percentile(t, 99):8.2f} {t.mean():8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
