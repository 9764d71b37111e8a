"""LeRobot v3.0 export: the layout LeRobot reads, and a round trip back to identical motor arrays
with images inside the codec's measured tolerance."""
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from studies.collect import package_version
from dataio.dataset import SCHEMA_VERSION, DatasetError, Episode, episode_path, list_episodes, load_episode, write_episode
from sim.episode import run_task_episode
from dataio.lerobot_format import CAMERAS, decode_video, export_lerobot, is_lerobot_dataset, read_lerobot
from robot_hal.urdf_spec import MOTOR_NAMES
from sim.world import World, WorldConfig

T = 12


def _twin_episode(seed: int, task: str = "take_kettle") -> Episode:
    """T steps of the expert in the twin, rendered: real camera images (edges, shading, texture)."""
    rec = {k: [] for k in ("left", "right", "motor", "target", "stages")}

    def on_step(t, obs, action, res, flags):
        for k, v in (("left", obs.left), ("right", obs.right), ("motor", obs.motor), ("target", action.target),
                     ("stages", flags)):
            rec[k].append(v)

    with World(WorldConfig(task=task, seed=seed)) as world:
        ep = run_task_episode(world, world.task.make_expert(), T, on_step=on_step)
    meta = {"schema_version": SCHEMA_VERSION, "package_version": package_version(), "task": task, "seed": seed,
            "stage_names": list(ep.stage_names), "control_rate_hz": 10.0, "condition": "nominal"}
    a = {k: np.stack(v) for k, v in rec.items()}
    return Episode(a["left"], a["right"], a["motor"].astype(np.float32), a["target"].astype(np.float32),
                   a["stages"], meta)


@pytest.fixture(scope="module")
def npz_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("npz")
    for i, seed in enumerate((3, 4)):
        write_episode(episode_path(d, i), _twin_episode(seed))
    return d


@pytest.fixture(scope="module")
def exported(npz_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "take_kettle"
    summary = export_lerobot(npz_dir, out, MOTOR_NAMES, quiet=True)
    assert summary["episodes"] == 2 and summary["frames"] == 2 * T
    return out


def test_round_trip_keeps_motor_exact_and_images_within_the_codec_tolerance(npz_dir, exported):
    assert is_lerobot_dataset(exported) and not is_lerobot_dataset(npz_dir)
    back = list(read_lerobot(exported))
    files = list_episodes(npz_dir)
    assert [n for n, _ in back] == [f.name for f in files]
    for (_, ep), f in zip(back, files):
        ref = load_episode(f)
        assert ep.meta == ref.meta
        for k in ("motor", "target", "stages"):
            a, b = getattr(ep, k), getattr(ref, k)
            assert a.dtype == b.dtype and np.array_equal(a, b), k
        for eye in ("left", "right"):
            d = np.abs(getattr(ep, eye).astype(int) - getattr(ref, eye).astype(int))
            assert getattr(ep, eye).shape == getattr(ref, eye).shape == (T, 128, 256, 3)
            # h264 yuv444p crf 0 is lossless in YUV; the RGB <-> YUV rounding measured max 2, mean ~0.4
            assert d.max() <= 3 and d.mean() < 0.6, (eye, d.max(), d.mean())


def test_the_layout_is_lerobot_v3(exported):
    info = json.loads((exported / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10
    assert info["total_episodes"] == 2 and info["total_frames"] == 2 * T and info["total_tasks"] == 1
    f = info["features"]
    assert f["observation.state"]["shape"] == [13] and f["action"]["shape"] == [13]
    assert f["observation.state"]["names"][9:12] == ["base_x", "base_y", "base_yaw"]
    for key in CAMERAS.values():
        assert f[key]["dtype"] == "video" and f[key]["shape"] == [128, 256, 3]
        assert f[key]["info"]["video.codec"] == "h264" and f[key]["info"]["video.fps"] == 10
    stats = json.loads((exported / "meta/stats.json").read_text())
    assert np.array(stats["observation.images.left"]["mean"]).shape == (3, 1, 1)  # LeRobot's image-stats shape
    assert {"min", "max", "mean", "std", "count", "q01", "q99"} <= set(stats["action"])
    assert stats["observation.state"]["count"] == [2 * T]

    tasks = pq.read_table(exported / "meta/tasks.parquet")
    assert tasks.column("task").to_pylist() == ["take_kettle"] and tasks.column("task_index").to_pylist() == [0]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]  # pandas restores the index

    eps = pq.read_table(exported / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["episode_index"], e["dataset_from_index"], e["dataset_to_index"], e["length"]) for e in eps] == [
        (0, 0, T, T), (1, T, 2 * T, T)]
    data = pq.read_table(exported / "data/chunk-000/file-000.parquet")
    assert data.column("index").to_pylist() == list(range(2 * T))
    assert np.allclose(data.column("timestamp").to_numpy(), np.tile(np.arange(T) / 10, 2))
    for e in eps:
        for key in CAMERAS.values():
            path = exported / info["video_path"].format(video_key=key, chunk_index=e[f"videos/{key}/chunk_index"],
                                                        file_index=e[f"videos/{key}/file_index"])
            assert len(decode_video(path)) == T and e[f"videos/{key}/to_timestamp"] == pytest.approx(T / 10)


def test_av1_is_smaller_and_lossy_but_close(npz_dir, exported, tmp_path):
    out = tmp_path / "av1"
    export_lerobot(npz_dir, out, MOTOR_NAMES, codec="av1", quiet=True)
    size = lambda d: sum(p.stat().st_size for p in d.rglob("*.mp4"))  # noqa: E731
    assert size(out) < size(exported)
    (_, ep), ref = next(read_lerobot(out)), load_episode(list_episodes(npz_dir)[0])
    d = np.abs(ep.left.astype(int) - ref.left.astype(int))
    assert np.array_equal(ep.motor, ref.motor) and d.mean() < 3.0, d.mean()


def test_bad_input_is_named(npz_dir, exported, tmp_path):
    with pytest.raises(FileExistsError, match="exists and is not empty"):
        export_lerobot(npz_dir, exported, MOTOR_NAMES, quiet=True)
    mixed = tmp_path / "mixed"
    write_episode(episode_path(mixed, 0), load_episode(list_episodes(npz_dir)[0]))
    other = load_episode(list_episodes(npz_dir)[1])
    write_episode(episode_path(mixed, 1), Episode(other.left, other.right, other.motor, other.target, other.stages,
                                                  {**other.meta, "task": "place_coffee"}))
    with pytest.raises(DatasetError, match=r"episode_000001.npz: meta task is 'place_coffee'.*'take_kettle'"):
        export_lerobot(mixed, tmp_path / "mixed_out", MOTOR_NAMES, quiet=True)
    assert not (tmp_path / "mixed_out").exists() and not list(tmp_path.glob("mixed_out.tmp-*"))  # nothing half-written
    bad = tmp_path / "old"
    (bad / "meta").mkdir(parents=True)
    (bad / "meta/info.json").write_text(json.dumps({"codebase_version": "v2.1", "features": {}}))
    with pytest.raises(DatasetError, match=r"old/meta/info.json: codebase_version 'v2.1'; this version reads 'v3.0' only"):
        list(read_lerobot(bad))


def test_the_exported_folder_follows_the_umask(npz_dir, tmp_path):
    """The export is built in a mkdtemp folder (0700) renamed into place: it now gets the umask's mode."""
    import os
    import stat

    old = os.umask(0o022)
    try:
        export_lerobot(npz_dir, tmp_path / "x", MOTOR_NAMES, quiet=True)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "x").stat().st_mode) == 0o755
