"""Episodes on disk → cached tensors → training batches (normalization, windows, augmentation, split).

    data = load_episodes("data/take_kettle", height=32, width=64)      # resized once, uint8 in memory
    train_idx, val_idx = split_indices(len(data), val_fraction=0.1, seed=0)
    norm = MotorNormalizer.fit([data.motor[i] for i in train_idx])
    sampler = SequenceSampler(data, train_idx, norm, batch_size=4, window=0, aug=cfg.data, seed=0)
    batch = sampler.batch(step)          # the same batch for the same (seed, step), always

Image preprocessing, shared by training and the online policy (msarnn.policy):
    `resize_images` — cv2.resize with INTER_AREA (pixel-area averaging, the right filter for
    downscaling: no aliasing) from the episode/camera size (128×256) to the model's H×W; identity
    when the size already matches. Images stay uint8 (T, 2, 3, H, W) in memory: 54 episodes × 150
    steps × 2 eyes are ~100 MB at 32×64, ~400 MB at 64×128, ~1.6 GB at 128×256.
    `to_model_images` — uint8 (..., H, W, 3) → float (..., 3, H, W) in [0, 1].

Motor normalization: per-dimension z-score with the mean and standard deviation of the training
episodes (std floored at STD_FLOOR = 1e-3 rad or m, so a DoF that never moves is not amplified);
the statistics travel inside every checkpoint.

Batches (`Batch`): left, right (B, T, 3, H, W) float [0, 1]; motor (B, T, D) normalized, the
clean R_t (the loss targets); motor_in (B, T, D) the model's motor input — R_t plus Gaussian noise
of std `motor_noise` in training (the SARNN lineage's input noise: the model learns to map a
perturbed state back to the demonstrated next state, which is what keeps closed loop from
drifting) and, with `motor_offset_noise`, a constant offset per sequence (noise the model cannot
average away: it has to recover the clean state from what the demonstrations look like);
otherwise the same tensor as motor; mask (B, T) bool — sequences shorter than the batch's longest are padded by repeating their last step
and masked out of the loss. With `window > 0` each sequence is a random window of that many
steps (its LSTM state starts from zeros at the window start); with 0 the whole episode (full BPTT).

Order and randomness are a pure function of (seed, step): episodes are visited in a fresh
permutation every epoch, windows and augmentation draws come from
np.random.default_rng((seed, step)). A resumed run therefore sees exactly the batches an
uninterrupted one would.

Augmentation (training only; msarnn.augment), drawn once per sequence and applied identically to every time step
and to both eyes: brightness, contrast, per-channel colour gain, an integer image shift with
edge replication, a zoom-out and a backdrop rectangle of a random colour that covers no task keypoint. Identical over time because L_p compares P̂_{t+1} (predicted from the images at
t) with the points extracted at t+1: a change of photometry or shift between t and t+1 would be
an unpredictable jump of the target. Identical across eyes because the stereo disparity between
the left and right points is what carries depth.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from msarnn.augment import augment
from msarnn.config import DataConfig
from msarnn.preprocess import resize_images  # noqa: F401  (torch-free home; re-exported)
from dataio.dataset import DatasetError, list_episodes, load_episode, load_self_mask

STD_FLOOR = 1e-3


def to_model_images(images: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 (..., H, W, 3) → float32 (..., 3, H, W) in [0, 1]."""
    t = torch.as_tensor(images)
    return t.movedim(-1, -3).float().div_(255.0)


from msarnn.preprocess import BASE, BASE_FRAMES, from_start_frame, to_start_frame  # noqa: E402,F401  (torch-free home)
from robot_hal.odometry import BASE_REPRS, BaseCodec  # noqa: E402


def model_motors(motors: Sequence[np.ndarray], base_frame: str = "world", base_repr: str = "pose") -> list[np.ndarray]:
    """Recorded episodes' (T, D) motor vectors (world frame) → float32 as the model sees them: the base
    in `base_frame`, as a pose or a per-step velocity (robot_hal.odometry.BaseCodec, the code the online
    policy runs). 13-D vectors only when either is not the identity."""
    codec = BaseCodec(base_frame, base_repr)
    if codec.identity:
        return [np.asarray(m, dtype=np.float32) for m in motors]
    return [codec.encode_sequence(m).astype(np.float32) for m in motors]


@dataclass
class MotorNormalizer:
    """z-score per DoF: x_n = (x − mean) / std. mean, std: (D,) float32.

    `base_frame` says in which frame the model sees the base pose: "world" (as the robot reports
    it) or "start" (relative to the episode's first observation, as odometry reset at the start
    would: the start position is then not given away by proprioception, only by the images).
    `base_repr` says whether x, y, yaw are a pose ("pose") or the per-step displacement ("velocity",
    robot_hal.odometry.BaseCodec). Both are part of the checkpoint's normalization, so the policy
    applies the same transform online (`codec()`)."""

    mean: np.ndarray
    std: np.ndarray
    base_frame: str = "world"
    base_repr: str = "pose"

    @classmethod
    def fit(cls, motors: Sequence[np.ndarray], base_frame: str = "world", base_repr: str = "pose") -> "MotorNormalizer":
        """Fit on motor sequences already expressed in `base_frame` and `base_repr` (model_motors)."""
        if not motors:
            raise ValueError("cannot fit a motor normalizer on zero episodes")
        allm = np.concatenate([np.asarray(m, dtype=np.float64) for m in motors], axis=0)
        return cls(mean=allm.mean(0).astype(np.float32),
                   std=np.maximum(allm.std(0), STD_FLOOR).astype(np.float32), base_frame=base_frame,
                   base_repr=base_repr)

    def codec(self) -> BaseCodec:
        """A fresh per-episode BaseCodec for this normalization's base frame and representation."""
        return BaseCodec(self.base_frame, self.base_repr)

    def normalize(self, x):
        if isinstance(x, torch.Tensor):
            return (x - torch.as_tensor(self.mean, device=x.device)) / torch.as_tensor(self.std, device=x.device)
        return ((np.asarray(x, dtype=np.float64) - self.mean) / self.std).astype(np.float32)

    def denormalize(self, x):
        if isinstance(x, torch.Tensor):
            return x * torch.as_tensor(self.std, device=x.device) + torch.as_tensor(self.mean, device=x.device)
        return np.asarray(x, dtype=np.float64) * self.std + self.mean

    def to_dict(self) -> dict:
        d = {"mean": [float(v) for v in self.mean], "std": [float(v) for v in self.std], "base_frame": self.base_frame}
        if self.base_repr != "pose":  # written only when set: checkpoints of the pose representation stay byte-identical
            d["base_repr"] = self.base_repr
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "MotorNormalizer":
        mean = np.asarray(d["mean"], dtype=np.float64)  # checked finite as float32 below, never a silent overflow
        std = np.asarray(d["std"], dtype=np.float64)
        if mean.shape != std.shape or mean.ndim != 1 or np.any(std <= 0):
            raise ValueError(f"bad motor normalization stats: mean {mean.shape}, std {std.shape} (must be (D,), std > 0)")
        limit = float(np.finfo(np.float32).max)
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(np.abs(mean) <= limit)
                and np.all(std <= limit)):
            raise ValueError("bad motor normalization stats: mean and std must be finite float32 values "
                             f"(|x| <= {limit:.3g})")
        mean, std = mean.astype(np.float32), std.astype(np.float32)
        frame = d.get("base_frame", "world")  # checkpoints from before the field: world frame
        if frame not in BASE_FRAMES or (frame == "start" and mean.shape[0] != 13):
            raise ValueError(f"bad motor normalization: base_frame {frame!r} not in {list(BASE_FRAMES)} "
                             f"(\"start\" needs the 13-D motor vector)")
        rep = d.get("base_repr", "pose")  # checkpoints from before the field: a pose
        if rep not in BASE_REPRS or (rep != "pose" and mean.shape[0] != 13):
            raise ValueError(f"bad motor normalization: base_repr {rep!r} not in {list(BASE_REPRS)} "
                             f"(\"velocity\" needs the 13-D motor vector)")
        return cls(mean=mean, std=std, base_frame=frame, base_repr=rep)


@dataclass
class EpisodeData:
    """All episodes, resized. images[e]: (T_e, 2, 3, H, W) uint8 torch (eye 0 left, 1 right); motor[e]: (T_e, D) float32;
    keypoints[e]: (T_e, 2, K, 2) float32 image positions of the task's keypoints (twin-only; NaN where unknown),
    or None when the dataset has none. label_from[e]: the first step whose R_t is a target (episode
    metadata `label_from`, written by studies.dagger: before it the learner acted, so those steps are
    inputs only); 0 for demonstrations."""

    images: list[torch.Tensor]
    motor: list[np.ndarray]
    names: list[str]
    height: int
    width: int
    keypoints: list[np.ndarray] | None = None
    label_from: list[int] | None = None
    commands: list[np.ndarray] | None = None  # commands[e]: (T_e, D) the target sent at step t (raw, as recorded)
    targets: list[np.ndarray] | None = None   # targets[e]: (T_e, D) the loss targets when they are not `motor`
    # (`use_command_targets`), in the same representation as `motor`; None: the states are the targets
    self_mask: torch.Tensor | None = None     # (2, 1, H, W) float in [0, 1]: the share of each resized pixel of the
    # start frames that shows the robot's own body (the dataset's self_mask.npz, dataio.dataset), or None

    def first_target(self, e: int) -> int:
        return 0 if self.label_from is None else self.label_from[e]

    def target(self, e: int) -> np.ndarray:
        """(T_e, D) what the model's motor output at step t−1 is trained towards at t: motor[e] (the next
        state) unless `targets` holds the commands."""
        return self.motor[e] if self.targets is None else self.targets[e]

    def __len__(self) -> int:
        return len(self.motor)


def episode_to_tensors(left: np.ndarray, right: np.ndarray, height: int, width: int) -> torch.Tensor:
    """(T, H0, W0, 3) uint8 ×2 → (T, 2, 3, height, width) uint8 torch."""
    both = np.stack([resize_images(left, height, width), resize_images(right, height, width)], axis=1)
    return torch.from_numpy(np.ascontiguousarray(both.transpose(0, 1, 4, 2, 3)))


def load_episodes(data_dir: str | Path, height: int, width: int,
                  log: Callable[[str], None] | None = None, min_length: int = 3) -> EpisodeData:
    """Load every episode_*.npz in `data_dir`, resize its images once (INTER_AREA). A LeRobot v3.0
    folder (meta/info.json) is read by msarnn.data_lerobot instead."""
    from dataio.lerobot_format import is_lerobot_dataset

    if is_lerobot_dataset(data_dir):
        from msarnn.data_lerobot import load_lerobot_episodes

        return load_lerobot_episodes(data_dir, height, width, log=log, min_length=min_length)
    files = list_episodes(data_dir)
    images, motor, names, keypoints, label_from, commands = [], [], [], [], [], []
    for k, path in enumerate(files):
        ep = load_episode(path)
        if ep.length < min_length:
            raise DatasetError(f"{path}: {ep.length} steps; training needs at least {min_length}")
        images.append(episode_to_tensors(ep.left, ep.right, height, width))
        source_shape = ep.left.shape[1:3]
        motor.append(ep.motor.astype(np.float32))
        commands.append(ep.target.astype(np.float32))
        names.append(path.name)
        keypoints.append(None if ep.keypoints_px is None else ep.keypoints_px.astype(np.float32))
        first = ep.meta.get("label_from", 0)
        if isinstance(first, bool) or not isinstance(first, int) or not 0 <= first < ep.length:
            raise DatasetError(f"{path}: meta 'label_from' = {first!r}; allowed an integer in [0, {ep.length})")
        label_from.append(first)
        if log is not None and (k + 1 == len(files) or (k + 1) % 10 == 0):
            log(f"loaded {k + 1}/{len(files)} episodes from {data_dir} (resized to {height}×{width})")
    have = [kp is not None for kp in keypoints]
    if any(have) and not all(have):
        raise DatasetError(f"{data_dir}: {sum(have)} of {len(have)} episodes hold keypoints_px; all or none must")
    if all(have) and len({kp.shape[2] for kp in keypoints}) > 1:
        raise DatasetError(f"{data_dir}: episodes hold different numbers of keypoints {sorted({kp.shape[2] for kp in keypoints})}")
    mask = load_self_mask(data_dir, source_shape) if files else None
    if mask is not None:
        mask = F.interpolate(torch.from_numpy(mask).float()[:, None], size=(height, width), mode="area")
    return EpisodeData(images=images, motor=motor, names=names, height=height, width=width,
                       keypoints=keypoints if all(have) else None, label_from=label_from, commands=commands,
                       self_mask=mask)


def command_targets(motor: np.ndarray, commands: np.ndarray) -> np.ndarray:
    """(T, D) observed states R_t and (T, D) the commands sent after observing them → (T, D) the loss targets
    of `[data] target = "command"`: row 0 the first state (never a target), row t the command sent at t − 1,
    so that the output the model makes at step t − 1 (from R_{t−1} and its images) is trained towards what
    the demonstrator commanded there, in place of the state R_t the arm then reached."""
    motor, commands = np.asarray(motor), np.asarray(commands)
    if motor.shape != commands.shape or motor.ndim != 2 or len(motor) < 1:
        raise ValueError(f"states {motor.shape} and commands {commands.shape} must both be (T, D), T ≥ 1")
    return np.concatenate([motor[:1], commands[:-1]]).astype(np.float32)


def use_command_targets(data: EpisodeData, base_frame: str, base_repr: str, source: str | Path = "") -> None:
    """Set `data.targets` to the episodes' commands (`command_targets`) in the representation the model
    predicts (`BaseCodec.encode_targets`: as a velocity, the displacement from the state observed a step
    earlier to the commanded pose). `data.motor` must still be the recorded world-frame states: call before
    `model_motors`, whose result the caller stores in data.motor. Raises DatasetError naming `source` when the episodes hold no commands."""
    if data.commands is None:
        raise DatasetError(f"{source}: these episodes hold no commanded targets; [data] target = 'command' needs "
                           f"them (allowed for this data: target = 'state')")
    codec = BaseCodec(base_frame, base_repr)
    targets = [command_targets(m, c) for m, c in zip(data.motor, data.commands)]
    data.targets = [codec.encode_targets(m, t).astype(np.float32) for m, t in zip(data.motor, targets)]


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Seeded episode split. At least one validation episode when val_fraction > 0 and n ≥ 2."""
    if n < 1:
        raise ValueError("no episodes to split")
    n_val = 0
    if val_fraction > 0 and n >= 2:
        n_val = min(n - 1, max(1, int(round(val_fraction * n))))
    perm = np.random.default_rng([seed, 7]).permutation(n)
    return sorted(int(i) for i in perm[n_val:]), sorted(int(i) for i in perm[:n_val])


@dataclass
class Batch:
    left: torch.Tensor    # (B, T, 3, H, W) float [0, 1]
    right: torch.Tensor   # (B, T, 3, H, W)
    motor: torch.Tensor   # (B, T, D) normalized, clean: the targets
    mask: torch.Tensor    # (B, T) bool
    motor_in: torch.Tensor | None = None  # (B, T, D) model input; None means `motor`
    keypoints: torch.Tensor | None = None  # (B, T, 2, K, 2) keypoint image positions (NaN: unknown), twin-only

    def __post_init__(self):
        if self.motor_in is None:
            self.motor_in = self.motor

    def to(self, device) -> "Batch":
        kp = None if self.keypoints is None else self.keypoints.to(device)
        return Batch(self.left.to(device), self.right.to(device), self.motor.to(device), self.mask.to(device),
                     self.motor_in.to(device), kp)


def mask_untaught(batch: Batch, first_targets: Sequence[int]) -> Batch:
    """Steps t < first_targets[b] of sequence b are inputs only (mask False: no target, no loss term)."""
    for b, first in enumerate(first_targets):
        if first > 0:
            batch.mask[b, :first] = False
    return batch


def pad_rows(rows: Sequence, t_max: int) -> torch.Tensor:
    """B sequences (T_i, D) → (B, t_max, D) float32, each padded by repeating its last row (as `collate` pads)."""
    out = []
    for m in rows:
        m = torch.as_tensor(np.asarray(m), dtype=torch.float32)
        if m.shape[0] < t_max:
            m = torch.cat([m, m[-1:].expand(t_max - m.shape[0], m.shape[1])], 0)
        out.append(m)
    return torch.stack(out)


def collate(items: list[tuple]) -> Batch:
    """items: (frames (T_i, 2, 3, H, W) float, motor (T_i, D) normalized[, keypoints (T_i, 2, K, 2) or None])
    → padded Batch (keypoints padded with NaN; present only when every item has them)."""
    t_max = max(it[0].shape[0] for it in items)
    frames, motors, masks, kps = [], [], [], []
    for it in items:
        f, m = it[0], it[1]
        kp = it[2] if len(it) > 2 else None
        ti = f.shape[0]
        m = torch.as_tensor(m, dtype=torch.float32)
        if ti < t_max:  # repeat the last step; masked out of the loss
            f = torch.cat([f, f[-1:].expand(t_max - ti, *f.shape[1:])], 0)
            m = torch.cat([m, m[-1:].expand(t_max - ti, m.shape[1])], 0)
        if kp is not None:
            kp = torch.as_tensor(np.asarray(kp, dtype=np.float32))
            if ti < t_max:
                kp = torch.cat([kp, torch.full((t_max - ti, *kp.shape[1:]), float("nan"))], 0)
        frames.append(f)
        motors.append(m)
        masks.append(torch.arange(t_max) < ti)
        kps.append(kp)
    fr = torch.stack(frames)  # (B, T, 2, 3, H, W)
    keypoints = torch.stack(kps) if all(k is not None for k in kps) else None
    return Batch(left=fr[:, :, 0], right=fr[:, :, 1], motor=torch.stack(motors), mask=torch.stack(masks),
                 keypoints=keypoints)


class SequenceSampler:
    """Deterministic batches: `batch(step)` depends only on (seed, step) and the data."""

    def __init__(self, data: EpisodeData, indices: Sequence[int], normalizer: MotorNormalizer,
                 batch_size: int, window: int = 0, aug: DataConfig | None = None, seed: int = 0):
        if not indices:
            raise ValueError("the sampler needs at least one training episode")
        self.data = data
        self.indices = list(indices)
        self.batch_size = batch_size
        self.window = window
        self.aug = aug if aug is not None else DataConfig()
        self.seed = seed
        self.motor = {i: normalizer.normalize(data.motor[i]) for i in self.indices}
        self.target = (self.motor if data.targets is None
                       else {i: normalizer.normalize(data.target(i)) for i in self.indices})
        self._perm_cache: dict[int, np.ndarray] = {}

    def _episode(self, k: int) -> int:
        """Episode of the k-th sample overall: one fresh permutation of the training set per epoch."""
        n = len(self.indices)
        epoch, pos = divmod(k, n)
        if epoch not in self._perm_cache:
            self._perm_cache = {epoch: np.random.default_rng([self.seed, 11, epoch]).permutation(n)}
        return self.indices[int(self._perm_cache[epoch][pos])]

    def batch(self, step: int) -> Batch:
        rng = np.random.default_rng([self.seed, 13, step])
        items, firsts, inputs = [], [], []
        for i in range(self.batch_size):
            e = self._episode(step * self.batch_size + i)
            imgs, mot = self.data.images[e], self.target[e]
            t = imgs.shape[0]
            start, length = 0, t
            if self.window and t > self.window:
                start, length = int(rng.integers(0, t - self.window + 1)), self.window
            frames = imgs[start:start + length].float().div_(255.0)
            kp = None if self.data.keypoints is None else self.data.keypoints[e][start:start + length]
            frames, kp = augment(frames, rng, self.aug, kp)
            items.append((frames, mot[start:start + length], kp))
            inputs.append(self.motor[e][start:start + length])
            firsts.append(self.data.first_target(e) - start)
        batch = mask_untaught(collate(items), firsts)
        if self.data.targets is not None:
            batch.motor_in = pad_rows(inputs, batch.motor.shape[1])
        if self.aug.motor_noise > 0 or self.aug.motor_offset_noise > 0:
            b, t, d = batch.motor.shape
            noise = rng.standard_normal(size=(b, t, d)) * self.aug.motor_noise
            if self.aug.motor_offset_noise > 0:   # drawn only when used: the rng stream of older runs is kept
                noise = noise + rng.standard_normal(size=(b, 1, d)) * self.aug.motor_offset_noise
            batch.motor_in = batch.motor_in + torch.from_numpy(noise.astype(np.float32))
        return batch

    def epochs(self, steps: int) -> float:
        return steps * self.batch_size / len(self.indices)


def full_sequences(data: EpisodeData, indices: Sequence[int], normalizer: MotorNormalizer,
                   batch_size: int) -> Iterator[Batch]:
    """Un-augmented whole episodes in fixed order, for validation (built lazily, batch by batch)."""
    for s in range(0, len(indices), batch_size):
        chunk = indices[s:s + batch_size]
        batch = mask_untaught(collate([(data.images[e].float().div_(255.0), normalizer.normalize(data.target(e)),
                                        None if data.keypoints is None else data.keypoints[e]) for e in chunk]),
                              [data.first_target(e) for e in chunk])
        if data.targets is not None:
            batch.motor_in = pad_rows([normalizer.normalize(data.motor[e]) for e in chunk], batch.motor.shape[1])
        yield batch


def dataset_task(data_dir: str | Path) -> str | None:
    """The task the episodes in `data_dir` demonstrate (from the first episode's metadata), or None."""
    from dataio.dataset import list_episodes, read_meta
    from dataio.lerobot_format import is_lerobot_dataset, lerobot_task

    if is_lerobot_dataset(data_dir):
        return lerobot_task(data_dir)
    files = list_episodes(data_dir)
    return read_meta(files[0]).get("task") if files else None


def dataset_control_rate(data_dir: str | Path) -> float | None:
    """The control rate [Hz] the episodes in `data_dir` were recorded at (meta control_rate_hz, LeRobot fps)."""
    from dataio.dataset import list_episodes, read_meta
    from dataio.lerobot_format import is_lerobot_dataset, lerobot_fps

    if is_lerobot_dataset(data_dir):
        return lerobot_fps(data_dir)
    files = list_episodes(data_dir)
    return float(read_meta(files[0])["control_rate_hz"]) if files else None
