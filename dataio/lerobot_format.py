"""Demonstrations as a LeRobot v3.0 dataset: export from, and read back into, this project's episodes.

    summary = export_lerobot("data/take_kettle", "exports/take_kettle", MOTOR_NAMES)   # `msarnn export-dataset`
    is_lerobot_dataset("exports/take_kettle")                              # True: meta/info.json is there
    for name, ep in read_lerobot("exports/take_kettle"): ...               # dataio.dataset.Episode objects

The layout is the one `lerobot.datasets.LeRobotDataset(repo_id, root=OUT)` reads from a local root
(codebase_version "v3.0"; docs/datasets.md shows the check with LeRobot itself):

    meta/info.json                         fps, features (names, dtypes, shapes), path templates, totals
    meta/stats.json                        per feature: min, max, mean, std, count, q01..q99
                                           (images per channel, (3, 1, 1), in [0, 1])
    meta/tasks.parquet                     the task (its name, e.g. "take_kettle") -> task_index
    meta/episodes/chunk-000/file-000.parquet   one row per episode: length, its rows in data/, its
                                           video files and time span, and `msarnn/meta` (the episode's
                                           own JSON metadata: seed, stage names, task settings, ...)
    data/chunk-000/file-000.parquet        one row per step t: observation.state (13) = R_t, action
                                           (13) = the target sent at t, stages (K) after t, timestamp
                                           = t / fps, frame_index, episode_index, index, task_index
    videos/observation.images.{left,right}/chunk-CCC/file-FFF.mp4   one file per episode and camera

State and action are float32 exactly as recorded (base pose in the world frame, as the robot
reports it; training applies its own odometry frame). Images are the only lossy part. Codecs:
  h264 (default): libx264, yuv444p, crf 0 — lossless in YUV; what remains is the RGB <-> YUV
                  conversion, measured at most 2 grey levels (mean 0.41) on a take_kettle episode,
                  and the files are smaller than the .npz episodes (docs/datasets.md)
  av1:            libsvtav1, yuv420p, crf 30 — LeRobot's own defaults; ~40 % smaller than h264 here,
                  lossy (mean |error| 1.8 grey levels, up to ~150 at sharp colour edges)
Every video has a key frame every 2 frames (as LeRobot writes them), so random access is cheap.

The export is written to a temporary folder beside OUT and renamed at the end: a killed export
leaves no half dataset. Bad input raises dataio.dataset.DatasetError naming the file and the field.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from dataio.atomic import apply_umask
from dataio.dataset import DatasetError, Episode, list_episodes, load_episode

CODEBASE_VERSION = "v3.0"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's default)
CAMERAS = {"left": "observation.images.left", "right": "observation.images.right"}
STATE, ACTION, STAGES = "observation.state", "action", "stages"
META_COLUMN = "msarnn/meta"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
GOP = 2


@dataclass(frozen=True)
class Codec:
    name: str      # the PyAV / FFmpeg encoder
    pix_fmt: str
    crf: int


CODECS = {"h264": Codec("libx264", "yuv444p", 0), "av1": Codec("libsvtav1", "yuv420p", 30)}
FORMATS = ("lerobot",)


def is_lerobot_dataset(path: str | Path) -> bool:
    return (Path(path) / INFO_PATH).is_file()


# ------------------------------------------------------------------------------------------ videos
def encode_video(frames: np.ndarray, path: Path, fps: int, codec: Codec) -> None:
    """(T, H, W, 3) uint8 RGB -> an mp4 whose frame t has pts t (time base 1/fps)."""
    import av

    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1: errors only, not its banner on every file
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w", format="mp4") as container:
        stream = container.add_stream(codec.name, rate=fps, options={"crf": str(codec.crf), "g": str(GOP)})
        stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], codec.pix_fmt
        for t, img in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
            frame.pts = t
            container.mux(stream.encode(frame))
        container.mux(stream.encode())


def decode_video(path: Path, start_s: float = 0.0, end_s: float | None = None) -> np.ndarray:
    """The frames of an mp4 with start_s <= time < end_s (all when end_s is None): (T, H, W, 3) uint8."""
    import av

    out = []
    eps = 1e-4  # LeRobot's timestamp tolerance
    try:
        with av.open(str(path)) as container:
            for frame in container.decode(video=0):
                t = float(frame.time)
                if t < start_s - eps or (end_s is not None and t >= end_s - eps):
                    continue
                out.append(frame.to_ndarray(format="rgb24"))
    except (OSError, ValueError) as e:  # av.error.* derive from OSError / ValueError
        raise DatasetError(f"{path}: unreadable video ({type(e).__name__}: {e})") from None
    if not out:
        raise DatasetError(f"{path}: no video frames between {start_s} s and {end_s} s")
    return np.stack(out)


# ------------------------------------------------------------------------------------------ export
def _feature_stats(x: np.ndarray, axis) -> dict[str, list]:
    x = np.asarray(x, dtype=np.float64)
    q = np.quantile(x, QUANTILES, axis=axis)
    stats = {"min": x.min(axis=axis), "max": x.max(axis=axis), "mean": x.mean(axis=axis), "std": x.std(axis=axis)}
    stats.update({f"q{int(round(p * 100)):02d}": q[i] for i, p in enumerate(QUANTILES)})
    return {k: np.asarray(v).tolist() for k, v in stats.items()}


def _image_stats(samples: list[np.ndarray]) -> dict[str, list]:
    """Per-channel statistics of (N, H, W, 3) uint8 frames scaled to [0, 1], shaped (3, 1, 1) as LeRobot keeps them."""
    x = np.concatenate(samples).reshape(-1, 3) / 255.0
    stats = _feature_stats(x, axis=0)
    stats = {k: [[[c]] for c in v] for k, v in stats.items()}
    stats["count"] = [int(sum(len(s) for s in samples))]
    return stats


def _check_alike(path: Path, ep: Episode, first: Episode) -> None:
    for key in ("task", "stage_names", "control_rate_hz"):
        if ep.meta.get(key) != first.meta.get(key):
            raise DatasetError(f"{path}: meta {key} is {ep.meta.get(key)!r}, the dataset's first episode has "
                               f"{first.meta.get(key)!r}; one LeRobot dataset holds one task at one rate")
    if ep.left.shape[1:] != first.left.shape[1:]:
        raise DatasetError(f"{path}: images are {ep.left.shape[1:]}, the first episode's {first.left.shape[1:]}")


def _tasks_table(tasks: list[str]):
    """meta/tasks.parquet as pandas writes a frame indexed by "task" (LeRobot reads it with pandas)."""
    import pyarrow as pa

    pandas_meta = {
        "index_columns": ["task"], "column_indexes": [],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                     "numpy_type": "int64", "metadata": None},
                    {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def export_lerobot(data_dir: str | Path, out: str | Path, motor_names: Sequence[str], codec: str = "h264",
                   crf: int | None = None, quiet: bool = False) -> dict:
    """Write the episodes of `data_dir` (episode_*.npz) as a LeRobot v3.0 dataset at `out` (must not exist).
    `motor_names`: the state/action feature names in motor order (robot_hal.urdf_spec.MOTOR_NAMES)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    motor_names = tuple(motor_names)
    from dataio.progress import progress

    if codec not in CODECS:
        raise ValueError(f"--codec {codec!r}: allowed {sorted(CODECS)}")
    spec = CODECS[codec] if crf is None else Codec(CODECS[codec].name, CODECS[codec].pix_fmt, int(crf))
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"--out {out}: exists and is not empty; choose another folder")
    files = list_episodes(data_dir)
    first = load_episode(files[0])
    fps = float(first.meta["control_rate_hz"])
    if fps != int(fps):
        raise DatasetError(f"{files[0]}: meta control_rate_hz {fps}; LeRobot needs an integer fps")
    fps = int(fps)
    task = str(first.meta["task"])
    stage_names = list(first.meta["stage_names"])
    h, w = first.left.shape[1:3]

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=out.name + ".tmp-", dir=out.parent))
    apply_umask(tmp, directory=True)  # mkdtemp makes 0700; the exported dataset is as readable as any folder the user makes
    try:
        rows: dict[str, list] = {k: [] for k in (STATE, ACTION, STAGES, "timestamp", "frame_index",
                                                 "episode_index", "index", "task_index")}
        episodes: list[dict] = []
        samples: dict[str, list[np.ndarray]] = {k: [] for k in CAMERAS.values()}
        index = 0
        bar = progress(len(files), f"export {Path(data_dir).name}", unit="ep", disable=quiet)
        for e, path in enumerate(files):
            ep = first if e == 0 else load_episode(path)
            _check_alike(path, ep, first)
            T = ep.length
            chunk, file = divmod(e, CHUNKS_SIZE)
            row = {"episode_index": e, "tasks": [task], "length": T, "data/chunk_index": 0, "data/file_index": 0,
                   "dataset_from_index": index, "dataset_to_index": index + T,
                   "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                   META_COLUMN: json.dumps(ep.meta, sort_keys=True), "msarnn/source": path.name}
            for eye, key in CAMERAS.items():
                frames = getattr(ep, eye)
                encode_video(frames, tmp / VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file),
                             fps, spec)
                samples[key].append(frames[:: max(1, T // 10)])
                row.update({f"videos/{key}/chunk_index": chunk, f"videos/{key}/file_index": file,
                            f"videos/{key}/from_timestamp": 0.0, f"videos/{key}/to_timestamp": T / fps})
            episodes.append(row)
            rows[STATE].extend(ep.motor.astype(np.float32))
            rows[ACTION].extend(ep.target.astype(np.float32))
            rows[STAGES].extend(ep.stages.astype(bool))
            rows["timestamp"].extend((np.arange(T) / fps).astype(np.float32))
            rows["frame_index"].extend(range(T))
            rows["episode_index"].extend([e] * T)
            rows["index"].extend(range(index, index + T))
            rows["task_index"].extend([0] * T)
            index += T
            bar.update(1)
        bar.close()

        d, k = len(motor_names), len(stage_names)
        data = pa.table({
            STATE: pa.array([r.tolist() for r in rows[STATE]], pa.list_(pa.float32(), d)),
            ACTION: pa.array([r.tolist() for r in rows[ACTION]], pa.list_(pa.float32(), d)),
            STAGES: pa.array([r.tolist() for r in rows[STAGES]], pa.list_(pa.bool_(), k)),
            "timestamp": pa.array(rows["timestamp"], pa.float32()),
            **{c: pa.array(rows[c], pa.int64()) for c in ("frame_index", "episode_index", "index", "task_index")}})
        (tmp / DATA_PATH.format(chunk_index=0, file_index=0)).parent.mkdir(parents=True)
        pq.write_table(data, tmp / DATA_PATH.format(chunk_index=0, file_index=0))
        (tmp / EPISODES_PATH.format(chunk_index=0, file_index=0)).parent.mkdir(parents=True)
        pq.write_table(pa.Table.from_pylist(episodes), tmp / EPISODES_PATH.format(chunk_index=0, file_index=0))
        pq.write_table(_tasks_table([task]), tmp / TASKS_PATH)

        state, action = np.stack(rows[STATE]), np.stack(rows[ACTION])
        stats = {STATE: _feature_stats(state, 0) | {"count": [index]},
                 ACTION: _feature_stats(action, 0) | {"count": [index]},
                 **{key: _image_stats(s) for key, s in samples.items()}}
        for key in ("frame_index", "episode_index", "index", "task_index", "timestamp"):
            stats[key] = _feature_stats(np.asarray(rows[key], dtype=np.float64)[:, None], 0) | {"count": [index]}
        (tmp / STATS_PATH).write_text(json.dumps(stats, indent=2))

        video_info = {"video.height": int(h), "video.width": int(w), "video.codec": "h264" if codec == "h264" else "av1",
                      "video.pix_fmt": spec.pix_fmt, "video.is_depth_map": False, "video.fps": fps,
                      "video.channels": 3, "has_audio": False}
        scalar = {"shape": [1], "names": None}
        features = {
            STATE: {"dtype": "float32", "shape": [d], "names": list(motor_names)},
            ACTION: {"dtype": "float32", "shape": [d], "names": list(motor_names)},
            STAGES: {"dtype": "bool", "shape": [k], "names": stage_names},
            **{key: {"dtype": "video", "shape": [int(h), int(w), 3], "names": ["height", "width", "channels"],
                     "info": dict(video_info)} for key in CAMERAS.values()},
            "timestamp": {"dtype": "float32", **scalar},
            **{c: {"dtype": "int64", **scalar} for c in ("frame_index", "episode_index", "index", "task_index")},
        }
        info = {"codebase_version": CODEBASE_VERSION, "robot_type": "stereo_msarnn_mobile_manipulator",
                "total_episodes": len(files), "total_frames": index, "total_tasks": 1,
                "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
                "fps": fps, "splits": {"train": f"0:{len(files)}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH,
                "features": features}
        (tmp / INFO_PATH).write_text(json.dumps(info, indent=2))
        if out.exists():
            out.rmdir()  # empty (checked above)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    return {"out": str(out), "format": f"lerobot {CODEBASE_VERSION}", "episodes": len(files), "frames": index,
            "task": task, "codec": f"{spec.name} {spec.pix_fmt} crf {spec.crf}", "size_mb": round(size / 2**20, 2)}


# -------------------------------------------------------------------------------------------- read
def _load_info(root: Path) -> dict:
    path = root / INFO_PATH
    try:
        info = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: not found; not a LeRobot dataset folder") from None
    except (OSError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: unreadable ({e})") from None
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise DatasetError(f"{path}: codebase_version {version!r}; this version reads {CODEBASE_VERSION!r} only")
    feats = info.get("features", {})
    for key, dim in ((STATE, 13), (ACTION, 13)):
        if key not in feats or list(feats[key].get("shape", [])) != [dim]:
            raise DatasetError(f"{path}: features.{key} must exist with shape [{dim}] (the motor layout of "
                               f"robot_hal.interface); has {feats.get(key)}")
    for key in CAMERAS.values():
        if feats.get(key, {}).get("dtype") != "video":
            videos = sorted(k for k, f in feats.items() if f.get("dtype") == "video")
            raise DatasetError(f"{path}: features.{key} must be a video feature; allowed camera keys "
                               f"{sorted(CAMERAS.values())}, this dataset has {videos}")
    return info


def _read_parquets(root: Path, folder: str):
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((root / folder).glob("*/*.parquet"))
    if not files:
        raise DatasetError(f"{root / folder}: no */*.parquet files")
    try:
        return pa.concat_tables([pq.read_table(f) for f in files])
    except (OSError, pa.ArrowException) as e:
        raise DatasetError(f"{root / folder}: unreadable parquet ({e})") from None


def lerobot_task(root: str | Path) -> str | None:
    """The dataset's (first) task string, from meta/tasks.parquet."""
    import pyarrow.parquet as pq

    path = Path(root) / TASKS_PATH
    if not path.is_file():
        return None
    table = pq.read_table(path)
    return str(table.column("task")[0]) if "task" in table.column_names and table.num_rows else None


def lerobot_fps(root: str | Path) -> float:
    """The dataset's frame rate, meta/info.json `fps` (the control rate of the episodes it holds)."""
    return float(_load_info(Path(root))["fps"])


def read_lerobot(root: str | Path) -> Iterator[tuple[str, Episode]]:
    """(name, Episode) for every episode of a LeRobot v3.0 dataset, in episode_index order.

    name: the source .npz file name when the dataset came from `msarnn export-dataset`, else
    "episode_XXXXXX". meta: the episode's own metadata when exported by this project; otherwise
    built from info.json (task from tasks.parquet, stage names from the `stages` feature)."""
    root = Path(root)
    info = _load_info(root)
    fps = float(info["fps"])
    episodes = _read_parquets(root, "meta/episodes").to_pylist()
    episodes.sort(key=lambda r: r["episode_index"])
    data = _read_parquets(root, "data")
    cols = data.column_names
    ep_col = data.column("episode_index").to_numpy()
    frame_col = data.column("frame_index").to_numpy()
    stage_names = list((info["features"].get(STAGES) or {}).get("names") or [])
    task = lerobot_task(root)
    for row in episodes:
        e = int(row["episode_index"])
        sel = np.flatnonzero(ep_col == e)
        sel = sel[np.argsort(frame_col[sel], kind="stable")]
        where = f"{root}: episode {e}"
        if len(sel) != int(row["length"]):
            raise DatasetError(f"{where}: {len(sel)} rows in data/, meta/episodes says length {row['length']}")
        take = data.take(sel)
        motor = np.asarray(take.column(STATE).to_pylist(), dtype=np.float32)
        target = np.asarray(take.column(ACTION).to_pylist(), dtype=np.float32)
        stages = (np.asarray(take.column(STAGES).to_pylist(), dtype=bool) if STAGES in cols
                  else np.zeros((len(sel), 0), dtype=bool))
        images = {}
        for eye, key in CAMERAS.items():
            path = root / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                    file_index=row[f"videos/{key}/file_index"])
            start = float(row[f"videos/{key}/from_timestamp"])
            images[eye] = decode_video(path, start, start + len(sel) / fps)
            if len(images[eye]) != len(sel):
                raise DatasetError(f"{path}: {len(images[eye])} frames for episode {e}, its data has {len(sel)} steps")
        if row.get(META_COLUMN):
            meta = json.loads(row[META_COLUMN])
        else:
            meta = {"schema_version": 1, "package_version": "lerobot", "task": task, "seed": e,
                    "stage_names": stage_names if STAGES in cols else [], "control_rate_hz": fps}
        name = row.get("msarnn/source") or f"episode_{e:06d}"
        ep = Episode(left=images["left"], right=images["right"], motor=motor, target=target, stages=stages, meta=meta)
        from dataio.dataset import _validate_arrays

        _validate_arrays(Path(where), ep.left, ep.right, ep.motor, ep.target, ep.stages, ep.meta)
        yield name, ep
