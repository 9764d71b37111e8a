"""The episode file format: round trip, atomic writes, and the loader's errors naming file and problem."""
import json

import numpy as np
import pytest

from dataio.dataset import (SCHEMA_VERSION, DatasetError, Episode, episode_path, list_episodes, load_episode,
                         read_meta, write_episode)


def make_episode(T=6, H=8, W=16, seed=0) -> Episode:
    rng = np.random.default_rng(seed)
    meta = {"schema_version": SCHEMA_VERSION, "package_version": "test", "task": "place_coffee", "seed": seed,
            "stage_names": ["coarse", "precise"], "control_rate_hz": 10.0}
    return Episode(
        left=rng.integers(0, 255, (T, H, W, 3), dtype=np.uint8),
        right=rng.integers(0, 255, (T, H, W, 3), dtype=np.uint8),
        motor=rng.normal(size=(T, 13)).astype(np.float32),
        target=rng.normal(size=(T, 13)).astype(np.float32),
        stages=np.zeros((T, 2), dtype=bool),
        meta=meta,
    )


def test_round_trip(tmp_path):
    ep = make_episode()
    path = episode_path(tmp_path, 3)
    write_episode(path, ep)
    back = load_episode(path)
    np.testing.assert_array_equal(back.left, ep.left)
    np.testing.assert_array_equal(back.motor, ep.motor)
    assert back.meta["task"] == "place_coffee" and back.length == 6
    assert read_meta(path)["seed"] == 0
    assert list_episodes(tmp_path) == [path]
    assert not list(tmp_path.glob("*.tmp")), "no temporary file may remain"


def test_truncated_file_is_named(tmp_path):
    path = episode_path(tmp_path, 0)
    write_episode(path, make_episode())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match=r"episode_000000\.npz.*(truncated|unreadable)"):
        load_episode(path)


def test_wrong_schema_version_is_named(tmp_path):
    ep = make_episode()
    path = tmp_path / "episode_000001.npz"
    np.savez_compressed(path, left=ep.left, right=ep.right, motor=ep.motor, target=ep.target, stages=ep.stages,
                        meta=np.array(json.dumps({**ep.meta, "schema_version": 99})))
    with pytest.raises(DatasetError, match=r"episode_000001\.npz: schema_version 99"):
        load_episode(path)


def test_wrong_shape_and_missing_entry(tmp_path):
    ep = make_episode()
    bad = Episode(ep.left, ep.right, ep.motor[:, :12], ep.target, ep.stages, ep.meta)
    with pytest.raises(DatasetError, match=r"'motor' must be \(T=6, 13\)"):
        write_episode(tmp_path / "episode_000002.npz", bad)
    path = tmp_path / "episode_000003.npz"
    np.savez_compressed(path, left=ep.left, meta=np.array(json.dumps(ep.meta)))
    with pytest.raises(DatasetError, match=r"episode_000003\.npz: missing entries"):
        load_episode(path)


def test_empty_folder(tmp_path):
    with pytest.raises(DatasetError, match="no episode_"):
        list_episodes(tmp_path)


def test_self_mask_round_trips_and_bad_masks_name_the_file(tmp_path):
    from dataio.dataset import SELF_MASK_FILE, load_self_mask, write_self_mask

    assert load_self_mask(tmp_path) is None                                   # optional
    mask = np.zeros((2, 4, 8), bool)
    mask[:, 2:, 5:] = True
    write_self_mask(tmp_path, mask)
    assert np.array_equal(load_self_mask(tmp_path, (4, 8)), mask)
    with pytest.raises(DatasetError, match=r"self_mask\.npz: mask is 4×8, the episodes' images 8×16"):
        load_self_mask(tmp_path, (8, 16))
    with pytest.raises(DatasetError, match=r"\(2, H, W\) bool"):
        write_self_mask(tmp_path, mask.astype(np.uint8))
    np.savez(tmp_path / SELF_MASK_FILE, mask=np.zeros((3, 4, 8), bool))
    with pytest.raises(DatasetError, match=r"self_mask\.npz: 'mask' must be \(2, H, W\) bool"):
        load_self_mask(tmp_path)
    (tmp_path / SELF_MASK_FILE).write_bytes(b"not a zip")
    with pytest.raises(DatasetError, match="self_mask.npz"):
        load_self_mask(tmp_path)
