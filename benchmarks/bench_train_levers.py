"""Training-step throughput levers on this CPU, measured as ratios in one run (issue 15, item 5).

    .venv/bin/python benchmarks/bench_train_levers.py                 # the cpu recipe's shapes, 6 rounds
    .venv/bin/python benchmarks/bench_train_levers.py --rounds 10 --threads 2

One training step = forward over B=4 windows of T=50 stereo frames (32×64, the cpu recipe), the loss
(L_j + α·L_p + L_k), backward, gradient clipping and Adam: what `msarnn train` does per step, on
random tensors (data loading is not timed). Every variant is built once, warmed up (torch.compile
compiles here; its compile time is printed apart), then the variants are timed in interleaved
rounds so that load from other processes falls on all of them alike. Printed: median seconds per
step and the speed-up against the first variant (the cpu recipe as it stood before 2026-12-15:
bf16 autocast, eager, one thread).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from msarnn.config import recipe  # noqa: E402
from msarnn.loss import msarnn_loss  # noqa: E402
from msarnn.train import build_model  # noqa: E402

VARIANTS = {  # name: (bf16, compile, channels_last, flush_denormal, batchnorm)
    "bf16 eager (the recipe until 2026-12-15)": (True, False, False, False, True),
    "fp32 eager": (False, False, False, False, True),
    "bf16 eager + flush denormal": (True, False, False, True, True),
    "bf16 eager + channels-last input": (True, False, True, False, True),
    "fp32 + torch.compile": (False, True, False, False, True),
    "bf16 + torch.compile (the recipe now)": (True, True, False, False, True),
    "bf16 + compile + channels-last input": (True, True, True, False, True),
    "bf16 + compile, BatchNorm removed (cost probe)": (True, True, False, False, False),
}


def make_step(bf16: bool, compile_: bool, channels_last: bool, batchnorm: bool, B: int, T: int, H: int, W: int,
              seed: int = 0):
    """One training step's closure. ``batchnorm=False`` swaps every BatchNorm2d for an identity: not a
    recipe (the model would train differently), only a probe of what the normalisation passes cost."""
    cfg = recipe("cpu")
    model = build_model(cfg)
    if not batchnorm:
        _strip_batchnorm(model)
    model.set_bf16(bf16)
    model.train()
    if compile_:
        model.set_encoder_fn(torch.compile(model.encoder))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(seed)
    left, right = torch.rand(B, T, 3, H, W, generator=g), torch.rand(B, T, 3, H, W, generator=g)
    if channels_last:
        left = left.flatten(0, 1).contiguous(memory_format=torch.channels_last).reshape(B, T, 3, H, W)
        right = right.flatten(0, 1).contiguous(memory_format=torch.channels_last).reshape(B, T, 3, H, W)
    motor = torch.randn(B, T, 13, generator=g)
    kp = torch.rand(B, T, 2, 1, 2, generator=g)

    def step():
        out, _ = model(left, right, motor)
        terms = msarnn_loss(out, motor, None, 0.1, 0.1, kp, 1.0)
        opt.zero_grad(set_to_none=True)
        terms.total.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()

    return step


def _strip_batchnorm(module: torch.nn.Module) -> None:
    for name, child in module.named_children():
        if isinstance(child, torch.nn.BatchNorm2d):
            setattr(module, name, torch.nn.Identity())
        else:
            _strip_batchnorm(child)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--threads", type=int, default=1, help="torch threads for every variant (the recipe: 1)")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--window", type=int, default=50)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    steps, compile_s = {}, {}
    for name, (bf16, comp, cl, denorm, bn) in VARIANTS.items():
        torch.set_flush_denormal(denorm)
        fn = make_step(bf16, comp, cl, bn, args.batch, args.window, 32, 64)
        t0 = time.perf_counter()
        fn()
        fn()
        compile_s[name] = time.perf_counter() - t0
        steps[name] = (fn, denorm)
    times = {n: [] for n in steps}
    for _ in range(args.rounds):
        for name, (fn, denorm) in steps.items():
            torch.set_flush_denormal(denorm)
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    base = float(np.median(next(iter(times.values()))))
    print(f"training step, B={args.batch} windows × T={args.window} × 2 eyes at 32×64, {args.threads} thread(s), "
          f"{args.rounds} interleaved rounds; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"{'variant':<42} {'median s/step':>14} {'speed-up':>9} {'first 2 steps s':>16}")
    for name, ts in times.items():
        med = float(np.median(ts))
        print(f"{name:<42} {med:>14.3f} {base / med:>8.2f}× {compile_s[name]:>16.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
