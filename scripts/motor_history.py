#!/usr/bin/env python3
"""Does a checkpoint read where to go from the images, or from the demonstration's motor history?

    .venv/bin/python scripts/motor_history.py --policy checkpoints/retrieve_clothing/msa --data data/rc-v3

Runs the model over demonstrations twice on the same frames: teacher-forced (the motor input at every
step is the demonstration's state, as in training) and free-running (from step 1 on the motor input is
the model's own previous prediction, as online, where the next state is where the last target took
the robot). At each of `--steps`, over the episodes, it compares how each demonstration's motor state
deviates from the episodes' mean with how the prediction deviates from the predictions' mean, per
degree of freedom group (base x, y, yaw; the arm's nine joints pooled) in the model's own motor view
(the base in the checkpoint's frame and representation):

    spread   the demonstrations' deviation (std over episodes; m, rad)
    R²       the share of those deviations the prediction reproduces (1 − Σ(p − d)² / Σd²; 1 = all,
             0 = no better than the mean demonstration, < 0 worse)
    slope    Σ p·d / Σ d²: 1 follows the demonstrations' deviation, 0 ignores it, > 1 over-responds

A model with teacher-forced R² near 1 and free R² near 0 copies where the demonstration is going from
its motor input: online, where that input is its own, it goes where the average demonstration goes
(docs/model.md, "Free-running stage 2"). By default the checkpoint's validation episodes of its own
data; `--all` for every episode of DATA (any demonstrations of the checkpoint's task).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

MIN_SPREAD = 2e-3  # m or rad: below it the demonstrations agree and there is nothing to follow
GROUPS = (("base x", (9,)), ("base y", (10,)), ("base yaw", (11,)), ("arm", tuple(range(9))))


def follow(demo: np.ndarray, pred: np.ndarray) -> tuple[float, float, float]:
    """demo, pred (E, K): E episodes' values of K degrees of freedom at one step → (spread, R², slope) of the
    predictions' deviation from their mean against the demonstrations' deviation from theirs, pooled over K.
    NaN R² and slope where the demonstrations deviate by less than MIN_SPREAD (nothing to follow)."""
    d = demo - demo.mean(0, keepdims=True)
    p = pred - pred.mean(0, keepdims=True)
    ss = float((d ** 2).sum())
    spread = float(np.sqrt(ss / d.size))
    if spread < MIN_SPREAD:
        return spread, float("nan"), float("nan")
    return spread, 1.0 - float(((p - d) ** 2).sum()) / ss, float((p * d).sum()) / ss


def rollout(hlstm, pl, pr, motor, free: bool):
    """Predictions (T, D) of R_{t+1} over one episode: pl, pr (T, N, 2), motor (T, D) normalized; teacher-forced
    (HierarchicalLSTM.sequence) or with the model's own previous prediction as the motor input from step 1 on
    (msarnn.stage2.free_running, as a free-running stage 2 trains it, without input noise)."""
    import torch

    from msarnn.stage2 import free_running

    if free:
        seq = free_running(hlstm, pl[None], pr[None], motor[None], torch.ones(1, dtype=torch.bool))
    else:
        seq = hlstm.sequence(pl[None], pr[None], motor[None])
    return seq.pred_motor[0].numpy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True, help="an MSARNN checkpoint or run folder")
    ap.add_argument("--data", required=True, type=Path, help="demonstrations of the checkpoint's task")
    ap.add_argument("--steps", default="20,40,60,100", help="comma-separated steps to compare at (default 20,40,60,100)")
    ap.add_argument("--all", action="store_true", help="every episode of DATA, not the checkpoint's validation ones")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = ap.parse_args()
    try:
        steps = sorted({int(s) for s in args.steps.split(",")})
    except ValueError:
        sys.exit(f"motor_history: --steps must be comma-separated whole numbers, got {args.steps!r}")
    if not steps or steps[0] < 1:
        sys.exit(f"motor_history: --steps must be ≥ 1 (a prediction of step t is made at t − 1), got {args.steps!r}")

    import torch

    from dataio.dataset import DatasetError, load_episode
    from msarnn.data import model_motors
    from msarnn.diagnostic_io import open_policy_on_data, print_rows

    opened = open_policy_on_data("motor_history", args.policy, args.data)
    paths, ckpt_dir, ck, policy = opened.paths, opened.ckpt_dir, opened.checkpoint, opened.policy
    names = {p.name: p for p in paths}
    if args.all:
        chosen = sorted(names)
    else:
        chosen = ck.meta.get("data", {}).get("val_episodes") or []
        missing = [n for n in chosen if n not in names]
        if not chosen or missing:
            sys.exit(f"motor_history: {args.data} does not hold {ckpt_dir}'s validation episodes "
                     f"({len(missing)} of {len(chosen)} missing); pass its own --data, or --all")
    if len(chosen) < 3:
        sys.exit(f"motor_history: {len(chosen)} episodes; the deviations need at least 3")
    norm = ck.normalizer
    demos, preds = [], {"teacher-forced": [], "free": []}
    for name in chosen:
        try:
            ep = load_episode(names[name])
        except DatasetError as e:
            sys.exit(f"motor_history: {e}")
        if ep.motor.shape[0] <= steps[-1]:
            sys.exit(f"motor_history: {names[name]} has {ep.motor.shape[0]} steps; --steps goes to {steps[-1]}")
        pl, pr = policy.episode_points(ep.left, ep.right)
        motor = model_motors([ep.motor], norm.base_frame, norm.base_repr)[0]
        with torch.no_grad():
            mz = torch.from_numpy(norm.normalize(motor).astype(np.float32))
            for mode in preds:
                preds[mode].append(norm.denormalize(rollout(policy.model.hlstm, pl, pr, mz, mode == "free")))
        demos.append(motor)
    rows = []
    for t in steps:
        d = np.stack([m[t] for m in demos])
        for group, idx in GROUPS:
            row = {"step": t, "dof": group}
            for mode, ps in preds.items():
                p = np.stack([x[t - 1] for x in ps])
                spread, r2, slope = follow(d[:, idx], p[:, idx])
                row.update({"spread": spread, f"r2_{mode}": r2, f"slope_{mode}": slope})
            rows.append(row)
    cols = [("step", "step", "{}"), ("DoF", "dof", "{}"), ("demonstrations' spread", "spread", "{:.3f}")]
    cols += [(f"{what} {mode}", f"{key}_{mode}", "{:.2f}") for what, key in (("R²", "r2"), ("slope", "slope"))
             for mode in preds]
    print_rows(f"{args.policy}: {len(chosen)} episodes of {args.data}; base in the {norm.base_frame} frame as a "
               f"{norm.base_repr}", cols, rows, args.json)

if __name__ == "__main__":
    main()
