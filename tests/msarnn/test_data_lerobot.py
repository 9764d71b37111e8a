"""`msarnn train --data` accepts a LeRobot v3.0 folder: the same episodes, names and motor data as the .npz folder."""
import numpy as np
from conftest import tiny_train_config

from msarnn.checkpoint import load_checkpoint
from msarnn.data import load_episodes
from msarnn.data import dataset_task
from msarnn.train import train
from dataio.lerobot_format import export_lerobot
from robot_hal.urdf_spec import MOTOR_NAMES


def test_a_lerobot_folder_loads_like_the_npz_folder_and_trains(dataset_dir, tmp_path):
    lerobot_dir = tmp_path / "lerobot"
    export_lerobot(dataset_dir, lerobot_dir, MOTOR_NAMES, quiet=True)
    a = load_episodes(dataset_dir, 16, 32)
    b = load_episodes(lerobot_dir, 16, 32)
    assert b.names == a.names == [f"episode_{i:06d}.npz" for i in range(4)]
    for ma, mb, ia, ib in zip(a.motor, b.motor, a.images, b.images):
        assert np.array_equal(ma, mb)
        assert ia.shape == ib.shape and (ia.int() - ib.int()).abs().max() <= 3
    assert dataset_task(lerobot_dir) == dataset_task(dataset_dir) == "synthetic"

    res = train(tiny_train_config(steps=2), lerobot_dir, tmp_path / "run", log=lambda m: None, quiet=True)
    meta = load_checkpoint(res.checkpoint).meta
    assert meta["data"]["task"] == "synthetic" and len(meta["data"]["train_episodes"]) == 3


def test_export_dataset_cli(dataset_dir, tmp_path, capsys):
    from msarnn.cli import main

    out = tmp_path / "exp"
    args = ["export-dataset", "--data", str(dataset_dir), "--format", "lerobot", "--out", str(out)]
    assert main(args) == 0
    assert '"episodes": 4' in capsys.readouterr().out and (out / "meta" / "info.json").is_file()
    assert main(args) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"msarnn export-dataset: error: --out {out}: exists and is not empty; choose another folder"]
