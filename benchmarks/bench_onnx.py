"""The ONNX-exported policy against the torch policy on one twin episode: agreement and latency.

    .venv/bin/python benchmarks/bench_onnx.py --policy checkpoints/take_kettle/msa

Runs episode 0 of the task's nominal scenario in closed loop with the torch policy (fp32, folded
encoder), records every observation, then replays them through a fresh torch policy and through
`msarnn.onnx_export.OnnxPolicy` (onnxruntime, one thread). Prints the max |difference| of the
targets and points over the episode, and the per-step latency (median, p99) of torch fp32, torch
with the checkpoint's bf16 setting, and onnxruntime, one thread each.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default="checkpoints/take_kettle/msa")
    ap.add_argument("--repeats", type=int, default=3, help="timed passes over the recorded episode")
    args = ap.parse_args(argv)
    import torch

    from msarnn.onnx_export import OnnxPolicy, export_onnx
    from msarnn.policy import MSARNNPolicy
    from sim.episode import run_task_episode
    from studies.scenario import load_scenario
    from sim.tasks import TaskConfig
    from sim.world import World, WorldConfig

    torch.set_num_threads(1)
    ref = MSARNNPolicy.from_checkpoint(args.policy, threads=1, bf16=False)
    spec = load_scenario(Path("scenarios") / ref.task / "nominal.toml").episode(0)
    observations = []

    class Recorder:
        def reset(self):
            ref.reset()

        def step(self, obs):
            observations.append(obs)
            return ref.step(obs)

    with World(WorldConfig(task=spec.task, seed=spec.seed, task_config=TaskConfig(**spec.task_config_kwargs()),
                           visual=spec)) as world:
        ep = run_task_episode(world, Recorder(), spec.horizon)
    with tempfile.TemporaryDirectory() as d:
        export_onnx(args.policy, Path(d) / "p.onnx")
        onx = OnnxPolicy(Path(d) / "p.onnx", threads=1)
        policies = {"torch fp32": ref, "torch (checkpoint's bf16 setting)": MSARNNPolicy.from_checkpoint(args.policy, threads=1),
                    "onnxruntime fp32": onx}
        targets, lat = {}, {n: [] for n in policies}
        for rep in range(args.repeats):
            for name, pol in policies.items():
                pol.reset()
                out = []
                for obs in observations:
                    t0 = time.perf_counter()
                    a = pol.step(obs)
                    lat[name].append(time.perf_counter() - t0)
                    out.append(a.target)
                targets[name] = np.stack(out)
    diff = float(np.abs(targets["torch fp32"] - targets["onnxruntime fp32"]).max())
    print(f"{args.policy}: {len(observations)} steps of {spec.task} nominal episode 0 (success {ep.success}); "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"max |target difference| torch fp32 vs onnxruntime over the episode: {diff:.2e} (rad | m)")
    for name, ts in lat.items():
        ms = np.array(ts) * 1e3
        print(f"{name:<36} median {np.median(ms):6.2f} ms   p99 {np.percentile(ms, 99):6.2f} ms   (1 thread)")
    return 0 if diff <= 1e-4 else 1


if __name__ == "__main__":
    raise SystemExit(main())
