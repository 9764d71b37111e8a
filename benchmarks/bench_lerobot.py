"""What a LeRobot v3.0 export keeps: size and image error of the round trip, per codec.

    .venv/bin/python benchmarks/bench_lerobot.py --data data/v2/take_kettle --episodes 2

Copies the first N episodes of a dataset folder, exports them with each codec
(`dataio.lerobot_format.export_lerobot`), reads them back (`read_lerobot`, what training uses) and
prints the export size, whether the motor/target/stage arrays are identical, and the mean / p99 /
max absolute image error in uint8 grey levels.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default="data/v2/take_kettle")
    ap.add_argument("--episodes", type=int, default=2)
    args = ap.parse_args(argv)
    from dataio.dataset import list_episodes, load_episode
    from dataio.lerobot_format import export_lerobot, read_lerobot
    from robot_hal.urdf_spec import MOTOR_NAMES

    files = list_episodes(args.data)[: args.episodes]
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "src"
        src.mkdir()
        for f in files:
            shutil.copy2(f, src / f.name)
        npz = sum(f.stat().st_size for f in files)
        print(f"{len(files)} episodes of {args.data} ({npz / 1e6:.1f} MB as .npz); "
              f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
        for codec in ("h264", "av1"):
            out = Path(d) / codec
            export_lerobot(src, out, MOTOR_NAMES, codec=codec)
            size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
            errs, same = [], True
            for (name, ep), f in zip(read_lerobot(out), files):
                orig = load_episode(f)
                same &= all(np.array_equal(getattr(ep, k), getattr(orig, k)) for k in ("motor", "target", "stages"))
                for eye in ("left", "right"):
                    errs.append(np.abs(getattr(ep, eye).astype(np.int16) - getattr(orig, eye).astype(np.int16)).ravel())
            e = np.concatenate(errs)
            print(f"{codec:<5} {size / 1e6:5.2f} MB  arrays identical: {same}  image error mean {e.mean():.2f} "
                  f"p99 {np.percentile(e, 99):.0f} max {e.max()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
