#!/usr/bin/env python3
"""Does a checkpoint's recurrent state know where the objects are in this episode?

    .venv/bin/python scripts/state_probe.py --policy checkpoints/open_microwave/msa --data data/om-square

Runs the model teacher-forced over the demonstrations of a twin dataset (which record the task
keypoints' image positions, `keypoints_px`) and fits, on the checkpoint's training episodes, a ridge
read-out from the motor LSTM's hidden state h^j — the state the motor head reads — to each keypoint's
place in this episode against the average demonstration at the same step (mean row, mean column and
disparity over the two eyes, each centred and scaled per step: msarnn.object_probe, the target of
`[stage2] object_weight`). Prints, per keypoint and feature, the share of that deviation the read-out
explains on the checkpoint's validation episodes (R², 1 = all of it, 0 = no better than the average
demonstration) and the feature's spread in model-input pixels. The disparity is the object's depth:
a policy whose state holds none of it cannot stop its base at the object's distance (docs/model.md,
"The object's depth"). Any MSARNN checkpoint, probed in training or not: the read-out is fitted here.
Twin-only: a real robot's demonstrations have no keypoints.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

FEATURES = ("row", "col", "disparity")


def ridge_r2(x_train: np.ndarray, y_train: np.ndarray, m_train: np.ndarray, x_val: np.ndarray, y_val: np.ndarray,
             m_val: np.ndarray, ridge: float = 1e-2) -> tuple[np.ndarray, np.ndarray]:
    """x (n, H), y (n, F), m (n, F) bool → (R² on the training rows, R² on the validation rows), each (F,), of a
    per-feature ridge line with bias (penalty `ridge` × the mean diagonal of XᵀX) fitted on the training rows
    whose mask is set. R² is against 0, the average demonstration (the targets are centred per step); NaN where
    a feature has fewer than 10 rows."""
    f = y_train.shape[1]
    r2_train, r2_val = np.full(f, np.nan), np.full(f, np.nan)
    xt = np.c_[x_train, np.ones(len(x_train))]
    xv = np.c_[x_val, np.ones(len(x_val))]
    for j in range(f):
        a, b = m_train[:, j], m_val[:, j]
        if a.sum() < 10 or b.sum() < 10:
            continue
        xa = xt[a]
        gram = xa.T @ xa
        lam = ridge * float(np.mean(np.diag(gram)))
        w = np.linalg.solve(gram + lam * np.eye(gram.shape[0]), xa.T @ y_train[a, j])
        for r2, x, y, m in ((r2_train, xt, y_train, a), (r2_val, xv, y_val, b)):
            sst = float((y[m, j] ** 2).sum())
            r2[j] = 1.0 - float(((y[m, j] - x[m] @ w) ** 2).sum()) / sst if sst > 0 else np.nan
    return r2_train, r2_val


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True, help="an MSARNN checkpoint or run folder")
    ap.add_argument("--data", required=True, type=Path, help="a twin dataset with keypoints_px (the checkpoint's own)")
    ap.add_argument("--from-step", type=int, default=0, help="use steps from this one on (default 0)")
    ap.add_argument("--to-step", type=int, default=10**6, help="… up to this one, exclusive (default: the end)")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = ap.parse_args()
    if args.from_step < 0 or args.to_step <= args.from_step:
        sys.exit(f"state_probe: need 0 ≤ --from-step < --to-step, got {args.from_step} and {args.to_step}")

    import torch

    from dataio.dataset import DatasetError, load_episode
    from dataio.fingerprint import dataset_fingerprint
    from msarnn.data import model_motors
    from msarnn.object_probe import ObjectTargets
    from msarnn.diagnostic_io import open_policy_on_data, print_rows

    opened = open_policy_on_data("state_probe", args.policy, args.data, why="pass the checkpoint's own --data")
    paths, ckpt_dir, ck, policy = opened.paths, opened.ckpt_dir, opened.checkpoint, opened.policy
    names = {p.name: p for p in paths}
    split = {k: ck.meta.get("data", {}).get(k) or [] for k in ("train_episodes", "val_episodes")}
    missing = [n for n in split["train_episodes"] + split["val_episodes"] if n not in names]
    if not split["val_episodes"] or missing:
        sys.exit(f"state_probe: {args.data} is not the data {ckpt_dir} was trained on "
                 f"({len(missing)} of its episodes missing, e.g. {missing[:2]}); pass the checkpoint's own --data")
    fp, then = dataset_fingerprint(args.data), ck.meta.get("data", {}).get("fingerprint")
    if then not in (None, fp):  # the same episode names, other contents (e.g. collected again elsewhere)
        print(f"state_probe: note: {args.data} ({fp}) is not the exact data {ckpt_dir} was trained on ({then}); "
              f"its split is used by name", file=sys.stderr)
    norm = ck.normalizer
    states, kps = {}, {}
    for name in split["train_episodes"] + split["val_episodes"]:
        try:
            ep = load_episode(names[name])
        except DatasetError as e:
            sys.exit(f"state_probe: {e}")
        if ep.keypoints_px is None:
            sys.exit(f"state_probe: {names[name]}: no keypoints_px (a twin dataset records them; a real robot's does not)")
        pl, pr = policy.episode_points(ep.left, ep.right)
        motor = model_motors([ep.motor], norm.base_frame, norm.base_repr)[0]
        with torch.no_grad():
            motor = torch.from_numpy(norm.normalize(motor).astype(np.float32))[None]
            seq = policy.model.hlstm.sequence(pl[None], pr[None], motor)
        states[name] = seq.h_motor[0].numpy().astype(np.float64)
        kps[name] = np.asarray(ep.keypoints_px, np.float64)
    train, val = split["train_episodes"], split["val_episodes"]
    targets = ObjectTargets.fit([kps[n] for n in train], list(range(len(train))))

    def rows(which):
        xs, ys, ms = [], [], []
        for n in which:
            y, m = targets.episode(kps[n])
            h = states[n]
            lo, hi = max(args.from_step, 1), min(args.to_step, len(h))
            if hi <= lo:
                continue
            xs.append(h[lo:hi])               # h^j after step t against the target of t - 1 (msarnn.object_probe)
            ys.append(y[lo - 1:hi - 1])
            ms.append(m[lo - 1:hi - 1])
        if not xs:
            sys.exit(f"state_probe: no steps in [{args.from_step}, {args.to_step}) in these episodes")
        return np.concatenate(xs), np.concatenate(ys), np.concatenate(ms)

    r2_train, r2_val = ridge_r2(*rows(train), *rows(val))
    h, w = policy.config.image_height, policy.config.image_width
    scale = {"row": h, "col": w, "disparity": w}
    lo, hi = args.from_step, min(args.to_step, targets.mean.shape[0])
    out = []
    for j in range(targets.features):
        k, feat = divmod(j, 3)
        feat = FEATURES[feat]
        spread = float(np.nanmean(np.where(targets.count[lo:hi, j] > 0, targets.spread[lo:hi, j], np.nan))) * scale[feat]
        out.append({"keypoint": k, "feature": feat, "spread_px": spread, "r2_train": float(r2_train[j]),
                    "r2_val": float(r2_val[j])})
    print_rows(f"{args.policy}: h^j read-out, steps [{lo}, {hi}), {len(train)} training / {len(val)} validation "
               f"episodes of {args.data} ({h}x{w} input)",
               [("keypoint", "keypoint", "{}"), ("feature", "feature", "{}"),
                ("spread over the demonstrations (px, mean per-step std)", "spread_px", "{:.2f}"),
                ("R² training", "r2_train", "{:.2f}"), ("R² validation", "r2_val", "{:.2f}")], out, args.json)

if __name__ == "__main__":
    main()
