"""On-disk demonstration episodes: one compressed `.npz` file per episode (numpy only, no PyBullet).

Written by `msarnn collect` (`studies.collect`), read by training (`msarnn.data`). Schema version 1:

    left, right   (T, H, W, 3) uint8   RGB stereo images, T = 150, H = 128, W = 256 by default
    motor         (T, D) float32       observed motor vector R_t, D = 13 (order: robot_hal.interface)
    target        (T, D) float32       the 13-D target sent at step t (after observing R_t)
    stages        (T, K) bool          task stage flags after step t, K = len(meta["stage_names"])
    meta          0-d str array        JSON: schema_version, package_version, task, seed, stage_names,
                                       control_rate_hz, task_settings, success, ...
  optional (twin-only, privileged; absent in datasets from real robots):
    keypoints_px  (T, 2, K, 2) float32 image positions of the task's K keypoints (sim.tasks: Task.keypoints)
                                       in the (left, right) image at step t, (row, col) normalized like
                                       attention points; NaN where behind the camera. A collection
                                       made with `--anchor-keypoints` appends the task's anchor keypoints
                                       (Task.anchor_keypoints) after them; meta["anchor_keypoints"] = A

Files are named `episode_XXXXXX.npz` by episode index. Writes are atomic (temporary file, fsync,
rename), so a killed collection never leaves a half-written episode behind.
"""
from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataio.atomic import atomic_file

SCHEMA_VERSION = 1
ARRAY_KEYS = ("left", "right", "motor", "target", "stages")
OPTIONAL_KEYS = ("keypoints_px",)
REQUIRED_META = ("schema_version", "package_version", "task", "seed", "stage_names", "control_rate_hz")


class DatasetError(ValueError):
    """A dataset file is missing, truncated, or does not match the schema. The message names the file."""


@dataclass
class Episode:
    left: np.ndarray
    right: np.ndarray
    motor: np.ndarray
    target: np.ndarray
    stages: np.ndarray
    meta: dict
    keypoints_px: np.ndarray | None = None  # (T, 2, K, 2) float32, twin-only

    @property
    def length(self) -> int:
        return int(self.motor.shape[0])


def episode_path(out_dir: str | Path, index: int) -> Path:
    return Path(out_dir) / f"episode_{index:06d}.npz"


def write_episode(path: str | Path, episode: Episode) -> None:
    """Validate and write atomically (tmp file in the same folder, fsync, os.replace)."""
    path = Path(path)
    meta = dict(episode.meta)
    meta.setdefault("schema_version", SCHEMA_VERSION)
    _validate_arrays(path, episode.left, episode.right, episode.motor, episode.target, episode.stages, meta)
    extra = {}
    if episode.keypoints_px is not None:
        _validate_keypoints(path, episode.keypoints_px, episode.length)
        extra["keypoints_px"] = np.asarray(episode.keypoints_px, dtype=np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as f:
        np.savez_compressed(
            f,
            left=episode.left,
            right=episode.right,
            motor=episode.motor.astype(np.float32),
            target=episode.target.astype(np.float32),
            stages=episode.stages.astype(bool),
            meta=np.array(json.dumps(meta, sort_keys=True)),
            **extra,
        )


SELF_MASK_FILE = "self_mask.npz"


def write_self_mask(data_dir: str | Path, mask: np.ndarray) -> Path:
    """`data_dir/self_mask.npz` (atomic): mask (2, H, W) bool, the pixels of the (left, right) start frames in
    which the robot sees its own body (PyBulletRobot.self_mask at the start pose), at the episodes' image size.
    Optional in a dataset; training uses it where a synthesised view from further back must leave the robot's
    body in place (msarnn.approach.approach_frames)."""
    mask = np.asarray(mask)
    if mask.ndim != 3 or mask.shape[0] != 2 or mask.dtype != bool:
        raise DatasetError(f"{data_dir}: a self mask is (2, H, W) bool, got {mask.shape} {mask.dtype}")
    path = Path(data_dir) / SELF_MASK_FILE
    with atomic_file(path) as f:
        np.savez_compressed(f, mask=mask)
    return path


def load_self_mask(data_dir: str | Path, image_shape: tuple[int, int] | None = None) -> np.ndarray | None:
    """(2, H, W) bool from `data_dir/self_mask.npz`, or None when the dataset has none; a mask of another size
    than the episodes' images (`image_shape` (H, W)) or not (2, H, W) bool is a DatasetError naming the file."""
    path = Path(data_dir) / SELF_MASK_FILE
    if not path.exists():
        return None

    def read(z):
        if "mask" not in z.files:
            raise DatasetError(f"{path}: no 'mask' entry (entries: {sorted(z.files)}); write it with write_self_mask")
        return z["mask"]

    mask = _read_npz(path, read)
    if mask.ndim != 3 or mask.shape[0] != 2 or mask.dtype != bool:
        raise DatasetError(f"{path}: 'mask' must be (2, H, W) bool, got {mask.shape} {mask.dtype}")
    if image_shape is not None and tuple(mask.shape[1:]) != tuple(image_shape):
        raise DatasetError(f"{path}: mask is {mask.shape[1]}×{mask.shape[2]}, the episodes' images "
                           f"{image_shape[0]}×{image_shape[1]}")
    return mask


def read_meta(path: str | Path) -> dict:
    """Read only the JSON metadata of an episode file (fast; validates the schema version)."""
    path = Path(path)

    def read(z):
        if "meta" not in z.files:
            raise DatasetError(f"{path}: no 'meta' entry; not an episode file (entries: {sorted(z.files)})")
        return json.loads(str(z["meta"]))

    meta = _read_npz(path, read)
    _validate_meta(path, meta)
    return meta


def _is_zip(path: Path) -> bool:
    """Does the file start like a zip archive (what every .npz is, even a truncated one)?"""
    with open(path, "rb") as f:
        return f.read(4) in (b"PK\x03\x04", b"PK\x05\x06")


def _read_npz(path: Path, read):
    """`read(z)` on the open .npz; a missing, truncated or corrupt file is a DatasetError naming it,
    and so is what is not an episode file at all (a folder, a video) — named as what it is."""
    if path.is_dir():
        raise DatasetError(f"{path}: is a folder; allowed: an episode file (episode_*.npz; `check-data` reads a folder)")
    if path.is_file() and not _is_zip(path):
        raise DatasetError(f"{path}: not an episode file (no .npz archive{', a ' + path.suffix + ' file' if path.suffix and path.suffix != '.npz' else ''}); "
                           f"allowed: an episode_*.npz that `msarnn collect` wrote")
    try:
        with np.load(path, allow_pickle=False) as z:
            return read(z)
    except DatasetError:
        raise
    except FileNotFoundError:
        raise DatasetError(f"{path}: file not found") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError, RecursionError) as e:
        raise DatasetError(f"{path}: unreadable or truncated episode file ({type(e).__name__}: {e})") from None


def load_episode(path: str | Path) -> Episode:
    """Load and fully validate one episode; raises DatasetError naming the file and the problem."""
    path = Path(path)

    def read(z):
        missing = [k for k in (*ARRAY_KEYS, "meta") if k not in z.files]
        if missing:
            raise DatasetError(f"{path}: missing entries {missing}; schema v{SCHEMA_VERSION} needs {list(ARRAY_KEYS) + ['meta']}")
        keypoints = z["keypoints_px"] if "keypoints_px" in z.files else None
        return {k: z[k] for k in ARRAY_KEYS}, keypoints, json.loads(str(z["meta"]))

    arrays, keypoints, meta = _read_npz(path, read)
    _validate_arrays(path, arrays["left"], arrays["right"], arrays["motor"], arrays["target"], arrays["stages"], meta)
    if keypoints is not None:
        _validate_keypoints(path, keypoints, arrays["motor"].shape[0])
    return Episode(meta=meta, keypoints_px=keypoints, **arrays)


def list_episodes(data_dir: str | Path) -> list[Path]:
    """Episode files in a folder, sorted by index. Raises DatasetError when the folder has none."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise DatasetError(f"{data_dir}: not a folder")
    files = sorted(data_dir.glob("episode_*.npz"))
    if not files:
        raise DatasetError(f"{data_dir}: no episode_*.npz files")
    return files


def _validate_meta(path: Path, meta: dict) -> None:
    if not isinstance(meta, dict):
        raise DatasetError(f"{path}: meta is not a JSON object")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise DatasetError(f"{path}: meta lacks {missing}")
    if meta["schema_version"] != SCHEMA_VERSION or isinstance(meta["schema_version"], bool):
        raise DatasetError(
            f"{path}: schema_version {meta['schema_version']!r}; this version reads schema_version {SCHEMA_VERSION} only"
        )
    names = meta["stage_names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise DatasetError(f"{path}: meta field 'stage_names': expected a non-empty list of names, got {names!r}")
    if not isinstance(meta["task"], str) or not meta["task"]:
        raise DatasetError(f"{path}: meta field 'task': expected a task name, got {meta['task']!r}")
    rate = meta["control_rate_hz"]
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0 < rate < 1e6:
        raise DatasetError(f"{path}: meta field 'control_rate_hz': expected a number > 0, got {rate!r}")
    seed = meta["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise DatasetError(f"{path}: meta field 'seed': expected an integer, got {seed!r}")


def _validate_arrays(path: Path, left, right, motor, target, stages, meta: dict) -> None:
    _validate_meta(path, meta)
    for name, img in (("left", left), ("right", right)):
        if img.dtype != np.uint8 or img.ndim != 4 or img.shape[-1] != 3:
            raise DatasetError(f"{path}: '{name}' must be (T, H, W, 3) uint8, got {img.shape} {img.dtype}")
    if left.shape != right.shape:
        raise DatasetError(f"{path}: 'left' {left.shape} and 'right' {right.shape} differ")
    T = left.shape[0]
    if T < 1 or left.shape[1] < 1 or left.shape[2] < 1:
        raise DatasetError(f"{path}: images must hold at least one step of at least 1×1 pixels, got {left.shape}")
    for name, arr in (("motor", motor), ("target", target)):
        if arr.dtype.kind not in "fiu":
            raise DatasetError(f"{path}: '{name}' must be numbers (float32), got dtype {arr.dtype}")
        if arr.shape != (T, 13):
            raise DatasetError(f"{path}: '{name}' must be (T={T}, 13), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise DatasetError(f"{path}: '{name}' holds non-finite values")
    k = len(meta["stage_names"])
    if stages.shape != (T, k):
        raise DatasetError(f"{path}: 'stages' must be (T={T}, K={k}) for stage_names {meta['stage_names']}, got {stages.shape}")
    if stages.dtype != np.bool_:
        raise DatasetError(f"{path}: 'stages' must be bool, got dtype {stages.dtype}")


def _validate_keypoints(path: Path, kp, length: int) -> None:
    kp = np.asarray(kp)
    if kp.ndim != 4 or kp.shape[0] != length or kp.shape[1] != 2 or kp.shape[3] != 2 or kp.dtype.kind != "f":
        raise DatasetError(f"{path}: 'keypoints_px' must be (T={length}, 2, K, 2) float, got {kp.shape} {kp.dtype}")
    if np.any(np.isinf(kp)):
        raise DatasetError(f"{path}: 'keypoints_px' holds infinite values (NaN marks 'behind the camera')")
