"""Table IV latency: MSARNN and the baselines, per control step, one CPU thread, measured in one run.

    .venv/bin/python benchmarks/bench_baselines_latency.py                       # take_kettle's shipped checkpoints
    .venv/bin/python benchmarks/bench_baselines_latency.py --task open_microwave --steps 300
    .venv/bin/python benchmarks/bench_baselines_latency.py --json out.json

Each policy is loaded from checkpoints/<task>/<variant> through the registry (studies.policies, the
runner's path) and stepped through the recorded observations of one demonstration (128×256 stereo
images and motor vectors from data/v2/<task>), episode after episode with reset() between them, as
in closed loop. Policies take turns step by step (round robin), so machine load hits all of them
alike. The time is `policy.step(obs)` end to end: resize, normalize, forward pass, de-normalize
(ACT: one chunk per step plus the temporal ensemble; DP: DDIM sampling on the steps whose action
queue is empty, a queue pop on the others — its median is a pop, its p99 a sampling step, so the
per-query time is printed as well). Paper, Table IV: MSARNN 33.3 ms (i7-1360P CPU), ACT 90.7 ms
(CPU), DP 188 ms (RTX 4090).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from studies.policies import load_policy  # noqa: E402
from robot_hal.interface import Observation  # noqa: E402
from dataio.dataset import list_episodes, load_episode  # noqa: E402

VARIANTS = ("msa", "act", "act_ap", "dp")


def recorded_observations(data_dir: Path, episode: int = 0) -> list[Observation]:
    ep = load_episode(list_episodes(data_dir)[episode])
    return [Observation(left=ep.left[t], right=ep.right[t], arm_position=ep.motor[t, :9].astype(np.float64),
                        arm_velocity=np.zeros(9), base=ep.motor[t, 9:].astype(np.float64), base_velocity=np.zeros(4),
                        timestamp=0.1 * t) for t in range(ep.length)]


def describe(policy) -> str:
    cfg = policy.config
    if cfg.variant in ("act", "act_ap"):
        return f"chunk {cfg.chunk_size}, one query per step, temporal ensembling k={cfg.temporal_ensemble_k}"
    if cfg.variant == "dp":
        return (f"DDIM {cfg.num_inference_steps} steps every {cfg.n_action_steps} control steps "
                f"(obs horizon {cfg.n_obs_steps}, {cfg.horizon} predicted)")
    return "one hierarchical-LSTM step per control step"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="take_kettle")
    ap.add_argument("--data", default=None, help="demonstrations to replay (default: /work/main/data/v2/<task> or data/v2/<task>)")
    ap.add_argument("--steps", type=int, default=300, help="timed steps per policy (after 10 warm-up steps)")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--root", type=Path, default=None,
                    help="folder holding one checkpoint folder per variant (default: checkpoints/<task>); latency does "
                         "not depend on the weights, so any checkpoint of the same architecture times the same")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args()
    torch.set_num_threads(1)
    data = Path(args.data) if args.data else next(p for p in (ROOT / "data" / "v2" / args.task,
                                                              Path("/work/main/data/v2") / args.task) if p.is_dir())
    obs = recorded_observations(data)
    root = args.root or ROOT / "checkpoints" / args.task
    policies = {v: load_policy(str(root / v)) for v in args.variants.split(",")}
    times: dict[str, list[float]] = {v: [] for v in policies}
    queries: dict[str, list[float]] = {v: [] for v in policies}
    for p in policies.values():
        p.reset()
    for k in range(10 + args.steps):
        t = k % len(obs)
        for v, p in policies.items():
            if t == 0:
                p.reset()
            t0 = time.perf_counter()
            action = p.step(obs[t])
            dt = time.perf_counter() - t0
            if k >= 10:
                times[v].append(dt)
                if action.info.get("queried", True):
                    queries[v].append(dt)
    torch_threads = torch.get_num_threads()
    print(f"# {args.task}, {args.steps} steps per policy, {torch_threads} torch thread, {platform.processor() or platform.machine()}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print("| policy | parameters | per control step: median (ms) | p99 (ms) | per forward pass / query: median (ms) | schedule |")
    print("|---|---|---|---|---|---|")
    out = {}
    for v, p in policies.items():
        ms = np.asarray(times[v]) * 1e3
        q = np.asarray(queries[v]) * 1e3
        n = sum(x.numel() for x in p.model.parameters())
        out[v] = {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
                  "query_median_ms": float(np.median(q)), "queries": int(q.size), "steps": int(ms.size),
                  "parameters": int(n), "schedule": describe(p)}
        print(f"| {v} | {n:,} | {out[v]['median_ms']:.1f} | {out[v]['p99_ms']:.1f} | {out[v]['query_median_ms']:.1f} "
              f"({q.size} queries) | {describe(p)} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"task": args.task, "date": time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()),
                                               "threads": torch_threads, "policies": out}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
