"""Training throughput of the recipes, and the study behind the `cpu` recipe, on a synthetic stereo task.

    .venv/bin/python benchmarks/bench_train.py                     # throughput: cpu recipe + a few paper-recipe steps
    .venv/bin/python benchmarks/bench_train.py --paper-steps 0     # cpu recipe only
    .venv/bin/python benchmarks/bench_train.py --study OUT --steps 600 --set model.image_height=32 ...
          # train one configuration on the synthetic task and measure closed-loop success (one JSON line)

Throughput = sequences (whole 150-step stereo episodes, or windows) per second of optimizer
steps, measured after warm-up steps (torch.compile's compilation is reported separately).

The synthetic task (`ReachTask`) stands in for the twin's demonstrations when none are on disk: a
stereo camera on a mobile base that drives 0.5 m forward (steps 0-50), then an arm whose 7 joints
are a fixed linear map of the gripper position reaches for a red object (50-110), closes its
fingers (110-120) and lifts (120-150). The object's place varies per episode, so the motion can
only be predicted from the images; a green distractor sits elsewhere on the table. Images are
128×256 like the camera's; 13-D motor vectors in the project's order. `closed_loop` runs a policy
against the same renderer: the motor state follows the policy's targets (step-limited), the object
is grasped when the fingers close within 3.5 cm of it; success = object lifted ≥ 8 cm.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from msarnn.config import TrainConfig, apply_overrides, recipe, validate  # noqa: E402
from msarnn.data import MotorNormalizer, SequenceSampler, load_episodes, split_indices  # noqa: E402
from msarnn.train import build_model, train_step  # noqa: E402
from dataio.dataset import Episode, episode_path, write_episode  # noqa: E402
from robot_hal.interface import ARM, BASE_POSE, BASE_X, BASE_Y, FINGERS, LIFT, MOTOR_DOF  # noqa: E402

T_EP = 150
H_IMG, W_IMG = 128, 256
FOCAL, CX, CY, CAM_HEIGHT, BASELINE = 110.0, 128.0, 40.0, 0.30, 0.12
TAUGHT_LATERAL = (-0.08, 0.0, 0.08)
G_HOME = np.array([0.12, -0.12, 0.25])  # gripper home in the robot/camera frame: (lateral, up, forward) [m]
J_HOME = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.8, 0.0])
OPEN, CLOSED = 0.04, 0.012
OBJ_Y = -(CAM_HEIGHT - 0.035)  # object centre height in the camera frame


def _smooth(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


class ReachTask:
    """Synthetic stereo reach-grasp-lift. All randomness from the seed given to the constructor."""

    def __init__(self, seed: int = 0):
        rng = np.random.default_rng([seed, 99])
        self.M = rng.uniform(-1.5, 1.5, size=(7, 3))           # joints = J_HOME + M (g − G_HOME)
        self.M_pinv = np.linalg.pinv(self.M)
        self.wall = (np.array([175, 172, 182]) + rng.integers(-12, 12, size=(1, W_IMG, 1))).clip(0, 255)
        self.table = (np.array([125, 92, 62]) + rng.integers(-10, 10, size=(H_IMG, W_IMG, 1))).clip(0, 255)

    # --- kinematics ----------------------------------------------------------------------------
    def motor_from(self, g, opening, base_x, base_y):
        m = np.zeros(MOTOR_DOF)
        m[ARM] = J_HOME + self.M @ (g - G_HOME)
        m[FINGERS] = opening / 2
        m[BASE_POSE], m[LIFT] = (base_x, base_y, 0.0), 0.3
        return m

    def gripper_from(self, motor):
        return G_HOME + self.M_pinv @ (motor[ARM] - J_HOME), float(motor[FINGERS].sum())

    # --- scene ---------------------------------------------------------------------------------
    def sample_scene(self, rng: np.random.Generator, lateral0: float):
        obj = np.array([rng.uniform(-0.12, 0.12), rng.uniform(1.0, 1.15)])      # world (lateral, forward)
        dis = np.array([rng.choice([-1, 1]) * rng.uniform(0.18, 0.3), rng.uniform(0.95, 1.25)])
        return {"obj": obj, "distractor": dis, "lateral0": lateral0}

    def render(self, motor, obj_cam, dis_cam, eye: int):
        """One 128×256 RGB uint8 image. eye 0: left camera (x = −b/2), 1: right (x = +b/2)."""
        base_x = motor[BASE_X]
        rows = np.arange(H_IMG)[:, None]
        cols = np.arange(W_IMG)[None, :]
        edge = CY + FOCAL * CAM_HEIGHT / max(1.6 - base_x, 0.2)
        img = np.where((rows < edge)[..., None], self.wall, self.table).astype(np.uint8)
        ex = -BASELINE / 2 if eye == 0 else BASELINE / 2
        g, opening = self.gripper_from(motor)
        items = [(dis_cam, 0.035, (40, 150, 60)), (obj_cam, 0.035, (200, 35, 30)), (g, 0.03, (70, 70, 78))]
        for p, radius, colour in sorted(items, key=lambda it: -it[0][2]):   # far to near
            z = max(p[2], 0.05)
            u, v, r = CX + FOCAL * (p[0] - ex) / z, CY - FOCAL * p[1] / z, FOCAL * radius / z
            mask = (rows - v) ** 2 + (cols - u) ** 2 <= r * r
            img[mask] = colour
            if colour == (70, 70, 78):  # two finger bars whose gap shows the opening
                half = FOCAL * (opening / 2 + 0.006) / z
                for side in (-1, 1):
                    fm = (np.abs(cols - (u + side * half)) <= max(1.0, 0.15 * r)) & (rows >= v) & (rows <= v + 1.6 * r)
                    img[fm] = (30, 30, 30)
        return img

    def cam(self, world_xz, y, motor):
        return np.array([world_xz[0] - motor[BASE_Y], y, world_xz[1] - motor[BASE_X]])

    # --- the expert ------------------------------------------------------------------------------
    def expert_motors(self, scene) -> np.ndarray:
        """(T, 13) the demonstrated motor states for a scene."""
        lateral0 = scene["lateral0"]
        obj_r = np.array([scene["obj"][0] - lateral0, OBJ_Y, scene["obj"][1] - 0.5])
        pre, lift = obj_r + [0, 0.10, 0], obj_r + [0, 0.15, 0]
        motors = []
        for t in range(T_EP):
            base_x = 0.5 * _smooth(t / 50)
            if t < 50:
                g = G_HOME
            elif t < 95:
                g = G_HOME + _smooth((t - 50) / 45) * (pre - G_HOME)
            elif t < 110:
                g = pre + _smooth((t - 95) / 15) * (obj_r - pre)
            elif t < 120:
                g = obj_r
            else:
                g = obj_r + _smooth((t - 120) / 25) * (lift - obj_r)
            opening = OPEN if t < 110 else OPEN + _smooth((t - 110) / 10) * (CLOSED - OPEN)
            motors.append(self.motor_from(g, opening, base_x, lateral0))
        return np.asarray(motors)

    def expert_episode(self, rng: np.random.Generator, lateral0: float, index: int) -> Episode:
        scene = self.sample_scene(rng, lateral0)
        motor = self.expert_motors(scene)
        lefts, rights = [], []
        for t, m in enumerate(motor):
            obj_cam = self.gripper_from(m)[0] if t >= 120 else self.cam(scene["obj"], OBJ_Y, m)
            dis_cam = self.cam(scene["distractor"], OBJ_Y, m)
            lefts.append(self.render(m, obj_cam, dis_cam, 0))
            rights.append(self.render(m, obj_cam, dis_cam, 1))
        motor = motor.astype(np.float32)
        target = np.concatenate([motor[1:], motor[-1:]], 0)
        meta = {"schema_version": 1, "package_version": "bench", "task": "synthetic_reach", "seed": index,
                "stage_names": ["lifted"], "control_rate_hz": 10.0,
                "scene": {"obj": scene["obj"].tolist(), "distractor": scene["distractor"].tolist(), "lateral0": lateral0}}
        return Episode(left=np.stack(lefts), right=np.stack(rights), motor=motor, target=target,
                       stages=np.zeros((T_EP, 1), bool), meta=meta)

    def write_dataset(self, folder: Path, n: int, seed: int) -> Path:
        rng = np.random.default_rng([seed, 5])
        for i in range(n):
            write_episode(episode_path(folder, i), self.expert_episode(rng, TAUGHT_LATERAL[i % 3], i))
        return folder

    # --- closed loop -------------------------------------------------------------------------------
    def closed_loop(self, policy, scene) -> dict:
        """Run `policy` (reset/step(obs) -> .target) for one episode of `scene` against the renderer."""
        from robot_hal.interface import Observation

        m = self.motor_from(G_HOME, OPEN, 0.0, scene["lateral0"])
        max_step = np.empty(MOTOR_DOF)  # per-step limits of this synthetic robot [rad | m]
        max_step[ARM], max_step[FINGERS], max_step[BASE_POSE], max_step[LIFT] = 0.15, 0.004, (0.03, 0.03, 0.05), 0.01
        grasped, best = False, np.inf
        policy.reset()
        for t in range(T_EP):
            g, _ = self.gripper_from(m)
            obj_cam = g if grasped else self.cam(scene["obj"], OBJ_Y, m)
            dis_cam = self.cam(scene["distractor"], OBJ_Y, m)
            obs = Observation.from_motor(self.render(m, obj_cam, dis_cam, 0), self.render(m, obj_cam, dis_cam, 1), m,
                                         timestamp=0.1 * t)
            target = policy.step(obs).target
            m = m + np.clip(target - m, -max_step, max_step)
            g, opening = self.gripper_from(m)
            dist = float(np.linalg.norm(g - self.cam(scene["obj"], OBJ_Y, m)))
            if not grasped:
                best = min(best, dist)
                if opening < 0.02 and dist < 0.035:
                    grasped = True
        lifted = grasped and (self.gripper_from(m)[0][1] - OBJ_Y) >= 0.08
        return {"success": bool(lifted), "grasped": grasped, "min_dist": best}

    def eval_scenes(self, n: int, seed: int = 12345) -> list[dict]:
        """Held-out scenes (a seed stream the datasets never use), cycling over the taught starts."""
        rng = np.random.default_rng([seed, 77])
        return [self.sample_scene(rng, TAUGHT_LATERAL[i % 3]) for i in range(n)]


class ReplayPolicy:
    """Plays a fixed motor trajectory (the oracle / blind baselines of the task)."""

    def __init__(self, motors: np.ndarray):
        self.motors, self.t = motors, 0

    def reset(self):
        self.t = 0

    def step(self, obs):
        from types import SimpleNamespace

        self.t += 1
        return SimpleNamespace(target=self.motors[min(self.t, len(self.motors) - 1)])


def make_synthetic_dataset(folder: Path, n: int = 54, seed: int = 0) -> Path:
    return ReachTask(seed).write_dataset(folder, n, seed)


# ----------------------------------------------------------------------------------------------------
# throughput

def measure_throughput(cfg: TrainConfig, data, steps: int, warmup: int, log) -> dict:
    train_idx, _ = split_indices(len(data), cfg.data.val_fraction, cfg.run.seed)
    norm = MotorNormalizer.fit([data.motor[i] for i in train_idx])
    sampler = SequenceSampler(data, train_idx, norm, cfg.optim.batch_size, cfg.data.window, cfg.data, cfg.run.seed)
    model = build_model(cfg)
    model.set_bf16(cfg.run.bf16)
    if cfg.run.compile:
        model.set_encoder_fn(torch.compile(model.encoder))
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
    times = []
    for step in range(warmup + steps):
        t0 = time.perf_counter()
        batch = sampler.batch(step)
        train_step(model, opt, batch, step, cfg)  # the trainer's own step: lr schedule, loss, clipping, Adam
        times.append(time.perf_counter() - t0)
        log(f"  step {step}: {times[-1]:.2f} s")
    steady = np.median(times[warmup:])
    seq_len = batch.left.shape[1]
    return {"first_step_s": times[0], "median_step_s": float(steady),
            "sequences_per_s": cfg.optim.batch_size / float(steady), "seq_len": int(seq_len),
            "frames_per_s": cfg.optim.batch_size * seq_len * 2 / float(steady)}


def _parse_sets(items):
    out = {}
    for it in items or []:
        key, _, val = it.partition("=")
        try:
            out[key] = json.loads(val)
        except json.JSONDecodeError:
            out[key] = val
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", help="episode folder (default: a synthetic dataset, generated once into --cache)")
    ap.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "msarnn_synth54"))
    ap.add_argument("--episodes", type=int, default=54)
    ap.add_argument("--cpu-steps", type=int, default=4)
    ap.add_argument("--paper-steps", type=int, default=2)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--set", action="append", help="override, e.g. --set model.image_height=64 (JSON values)")
    ap.add_argument("--study", metavar="OUT", help="train once with the overrides, then evaluate closed loop")
    ap.add_argument("--steps", type=int, help="(study) optimizer steps")
    ap.add_argument("--eval-episodes", type=int, default=18)
    args = ap.parse_args(argv)
    log = lambda s: print(s, flush=True)  # noqa: E731
    if args.threads:
        torch.set_num_threads(args.threads)
    data_dir = Path(args.data) if args.data else Path(args.cache)
    if not args.data and not (data_dir / f"episode_{args.episodes - 1:06d}.npz").exists():
        t0 = time.perf_counter()
        make_synthetic_dataset(data_dir, args.episodes)
        log(f"wrote {args.episodes} synthetic episodes to {data_dir} in {time.perf_counter() - t0:.0f} s")
    sets = _parse_sets(args.set)

    if args.study:
        from msarnn.policy import MSARNNPolicy
        from msarnn.train import train

        cfg = validate(apply_overrides(recipe("cpu"), {**sets, "optim.steps": args.steps}))
        t0 = time.perf_counter()
        res = train(cfg, data_dir, args.study, log=log)
        wall = time.perf_counter() - t0
        policy = MSARNNPolicy.from_checkpoint(res.checkpoint, threads=None)
        task = ReachTask(0)
        results = [task.closed_loop(policy, scene) for scene in task.eval_scenes(args.eval_episodes)]
        summary = {"overrides": sets, "steps": cfg.optim.steps, "train_wall_s": round(wall, 1),
                   "val": res.val_metrics, "success": sum(r["success"] for r in results),
                   "grasped": sum(r["grasped"] for r in results), "n": len(results),
                   "median_min_dist_m": float(np.median([r["min_dist"] for r in results]))}
        print("STUDY " + json.dumps(summary), flush=True)
        return 0

    results = {}
    for name, steps in (("cpu", args.cpu_steps), ("paper", args.paper_steps)):
        if steps <= 0:
            continue
        cfg = recipe(name)
        cfg = replace(cfg, run=replace(cfg.run, device="cpu"))
        cfg = validate(apply_overrides(cfg, sets)) if name == "cpu" else cfg
        data = load_episodes(data_dir, cfg.model.image_height, cfg.model.image_width)
        log(f"{name} recipe: {cfg.model.image_height}×{cfg.model.image_width}, batch {cfg.optim.batch_size}, "
            f"window {cfg.data.window or 'full'}, bf16 {cfg.run.bf16}, compile {cfg.run.compile}, "
            f"threads {torch.get_num_threads()}")
        r = measure_throughput(cfg, data, steps, warmup=1 if steps > 1 else 0, log=log)
        results[name] = r
        log(f"{name} recipe: {r['sequences_per_s']:.3f} sequences/s ({r['median_step_s']:.2f} s per step of "
            f"{cfg.optim.batch_size}×{r['seq_len']} stereo steps, {r['frames_per_s']:.0f} frames/s; first step "
            f"{r['first_step_s']:.1f} s)")
        del data
    print("RESULT " + json.dumps(results), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
