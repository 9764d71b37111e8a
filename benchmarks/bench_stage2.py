#!/usr/bin/env python3
"""Seconds per stage-2 update: the hierarchical LSTM's step loop against its fast sequence forward.

    .venv/bin/python benchmarks/bench_stage2.py                 # B = 8 and 16, T = 150, the shipped sizes
    .venv/bin/python benchmarks/bench_stage2.py --batch 8 --repeats 15 --threads 1

One "update" = forward over B whole episodes of T steps + the project's loss (msarnn.loss) + backward
+ Adam step, on random points and motors (the cost does not depend on the values). `loop` is
`MSARNN.forward`'s way (`HierarchicalLSTM.step` per step, heads inside the loop); `sequence` is
`HierarchicalLSTM.sequence` as stage 2 uses it (msarnn.stage2.forward_cached); `free` is a
free-running stage 2's (`[stage2] free_run = 1`, msarnn.stage2.free_running: each step's motor input
is the previous prediction, so a step loop). All measured alternately in one run, so a shared
machine's load hits them alike; medians and the ratios to `sequence` are printed, and the largest
output difference between loop and sequence as a check that they compute the same.
"""
from __future__ import annotations

import argparse
import statistics
import time

import torch

from msarnn.hlstm import HierarchicalLSTM
from msarnn.loss import msarnn_loss
from msarnn.model import SequenceOutput
from msarnn.stage2 import free_running


def loop_forward(hl: HierarchicalLSTM, pl, pr, m):
    b = m.shape[0]
    state = hl.initial_state(b)
    outs = []
    for i in range(m.shape[1]):
        ol, orr, oj, state = hl.step(pl[:, i], pr[:, i], m[:, i], state)
        outs.append((ol, orr, oj))
    return tuple(torch.stack(v, 1) for v in zip(*outs))


def seq_forward(hl: HierarchicalLSTM, pl, pr, m):
    s = hl.sequence(pl, pr, m)
    return s.pred_left, s.pred_right, s.pred_motor


def free_forward(hl: HierarchicalLSTM, pl, pr, m):
    s = free_running(hl, pl, pr, m, torch.ones(m.shape[0], dtype=torch.bool))
    return s.pred_left, s.pred_right, s.pred_motor


def update(hl, opt, fwd, pl, pr, m) -> float:
    t0 = time.perf_counter()
    ol, orr, oj = fwd(hl, pl, pr, m)
    terms = msarnn_loss(SequenceOutput(pl, pr, ol, orr, oj), m, None, alpha=0.1)
    opt.zero_grad(set_to_none=True)
    terms.total.backward()
    torch.nn.utils.clip_grad_norm_(hl.parameters(), 1.0)
    opt.step()
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, nargs="+", default=[8, 16])
    ap.add_argument("--steps", type=int, default=150, help="T, steps per episode")
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), T = {args.steps}, N = 6, D = 13, hidden 64/64/192")
    for b in args.batch:
        torch.manual_seed(0)
        hl = HierarchicalLSTM(6, 13, 64, 64)
        opt = torch.optim.Adam(hl.parameters(), lr=1e-3)
        pl, pr = torch.rand(b, args.steps, 6, 2), torch.rand(b, args.steps, 6, 2)
        m = torch.randn(b, args.steps, 13)
        with torch.no_grad():
            diff = max(float((x - y).abs().max()) for x, y in zip(loop_forward(hl, pl, pr, m), seq_forward(hl, pl, pr, m)))
        times = {"loop": [], "sequence": [], "free": []}
        for r in range(args.repeats + 1):
            for name, fwd in (("loop", loop_forward), ("sequence", seq_forward), ("free", free_forward)):
                t = update(hl, opt, fwd, pl, pr, m)
                if r > 0:  # the first round warms up the allocator
                    times[name].append(t)
        a, s, f = (statistics.median(times[k]) for k in ("loop", "sequence", "free"))
        print(f"B = {b:>3}: loop {a:.3f} s/update, sequence {s:.3f} s/update, free-running {f:.3f} s/update "
              f"(median of {args.repeats}); loop/sequence {a / s:.2f}x, free/sequence {f / s:.2f}x; "
              f"max output difference {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
