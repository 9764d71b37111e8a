import argparse
import csv
import dataclasses
import subprocess
import sys

import pytest
import torch
from conftest import offset_commands, tiny_train_config, write_synthetic_dataset

from msarnn.checkpoint import CheckpointError, load_checkpoint, step_checkpoints
from msarnn.config import ConfigError, load_toml
from msarnn.train import lr_at, train
from msarnn.train_cli import add_cli

quiet = lambda msg: None  # noqa: E731


class Kill(Exception):
    pass


def _weights(run):
    return load_checkpoint(run).state_dict


def test_training_writes_config_curves_and_checkpoints(dataset_dir, tmp_path):
    run = tmp_path / "run"
    res = train(tiny_train_config(steps=6), dataset_dir, run, log=quiet)
    assert res.steps == 6 and res.checkpoint.name == "step_00000006"
    assert [p.name for p in step_checkpoints(run)] == ["step_00000004", "step_00000006"]  # keep_checkpoints = 2
    assert load_toml(run / "config.toml")["optim"]["steps"] == 6
    rows = list(csv.DictReader(open(run / "losses.csv")))
    assert [int(r["step"]) for r in rows if r["split"] == "train"] == [2, 4, 6]
    assert [int(r["step"]) for r in rows if r["split"] == "val"] == [3, 6]
    assert (run / "losses.png").stat().st_size > 1000
    assert res.val_metrics["motor"] > 0
    meta = load_checkpoint(run).meta
    assert len(meta["data"]["train_episodes"]) == 3 and meta["data"]["val_episodes"] == [
        n for n in ("episode_000000.npz", "episode_000001.npz", "episode_000002.npz", "episode_000003.npz")
        if n not in meta["data"]["train_episodes"]]


def test_killed_and_resumed_run_equals_an_uninterrupted_run(dataset_dir, tmp_path):
    cfg = tiny_train_config(steps=7)  # checkpoints every 2 steps
    train(cfg, dataset_dir, tmp_path / "straight", log=quiet)

    def kill_after_5(step, metrics):
        if step == 5:
            raise Kill()

    with pytest.raises(Kill):
        train(cfg, dataset_dir, tmp_path / "killed", on_step=kill_after_5, log=quiet)
    assert load_checkpoint(tmp_path / "killed").step == 4
    res = train(cfg, dataset_dir, tmp_path / "killed", log=quiet)  # automatic resume
    assert res.resumed_from == 4 and res.steps == 7
    a, b = _weights(tmp_path / "straight"), _weights(tmp_path / "killed")
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    rows = lambda run: [(r["step"], r["split"], r["loss"]) for r in csv.DictReader(open(run / "losses.csv"))]  # noqa: E731
    assert rows(tmp_path / "straight") == rows(tmp_path / "killed")


def test_resume_refuses_a_different_variant(dataset_dir, tmp_path):
    run = tmp_path / "run"
    train(tiny_train_config(steps=2), dataset_dir, run, log=quiet)
    other = tiny_train_config("sa", steps=4)
    with pytest.raises(ConfigError, match="model.variant: checkpoint 'msa', now 'sa'"):
        train(other, dataset_dir, run, log=quiet)
    with pytest.raises(CheckpointError, match="holds no checkpoint"):
        train(tiny_train_config(steps=2), dataset_dir, tmp_path / "empty", resume="require", log=quiet)


def test_the_model_overfits_a_tiny_sequence_set(tmp_path):
    data = write_synthetic_dataset(tmp_path / "d", n=2, T=10)
    cfg = tiny_train_config(steps=80, lr=1e-2, warmup_steps=0)
    cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, val_fraction=0.0, brightness=0.0, contrast=0.0,
                                                            color=0.0, shift_px=0),
                              run=dataclasses.replace(cfg.run, checkpoint_every=1000, log_every=1))
    train(cfg, data, tmp_path / "run", log=quiet)
    losses = [float(r["loss"]) for r in csv.DictReader(open(tmp_path / "run" / "losses.csv"))]
    first, last = losses[0], min(losses[-10:])
    assert last < first / 10, (first, last)


def test_lr_schedule_warms_up_and_decays():
    cfg = tiny_train_config(steps=100, lr=1e-3, lr_schedule="cosine", warmup_steps=10, lr_min_ratio=0.1)
    assert lr_at(0, cfg) == pytest.approx(1e-4) and lr_at(9, cfg) == pytest.approx(1e-3)
    assert lr_at(10, cfg) == pytest.approx(1e-3) and lr_at(100, cfg) == pytest.approx(1e-4)
    assert lr_at(40, cfg) > lr_at(70, cfg)


def test_cli_registers_train_with_an_example_epilog():
    parser = argparse.ArgumentParser(prog="msarnn")
    sub = parser.add_subparsers()
    p = add_cli(sub)
    assert "msarnn train --data" in p.epilog
    args = parser.parse_args(["train", "--data", "D", "--out", "R", "--variant", "mono", "--steps", "3"])
    assert args.func.__name__ == "cli_main" and args.variant == "mono" and args.steps == 3
    from msarnn.train_cli import config_from_args

    args = parser.parse_args(["train", "--data", "D", "--out", "R-none", "--target", "command"])
    assert config_from_args(args).data.target == "command"
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--data", "D", "--out", "R", "--target", "action"])


def test_cli_trains_end_to_end_in_a_subprocess(dataset_dir, tmp_path):
    """The handler through argparse, in a fresh interpreter (what `msarnn train` runs)."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text('recipe = "cpu"\n[model]\nimage_height = 16\nimage_width = 32\nchannels = [4, 4, 4]\n'
                   'num_points = 2\npoint_hidden = 8\nmotor_hidden = 8\n[optim]\nbatch_size = 2\n'
                   '[run]\nbf16 = false\ncompile = false\nlog_every = 1\n[stage2]\nsteps = 2\nbatch_size = 2\nwarmup_steps = 1\n')
    code = ("import argparse, sys; from msarnn.train_cli import add_cli; p = argparse.ArgumentParser(); "
            "s = p.add_subparsers(); add_cli(s); a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))")
    out = subprocess.run([sys.executable, "-c", code, "train", "--data", str(dataset_dir), "--out", str(tmp_path / "r"),
                          "--config", str(cfg), "--steps", "2", "--seed", "5"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "step      2/4" in out.stdout and "stage 2: cached" in out.stdout and "step      4/4" in out.stdout
    assert load_checkpoint(tmp_path / "r").meta["train_config"]["run"]["seed"] == 5


def test_bad_data_leaves_no_run_folder_behind(tmp_path):
    from msarnn.train import train
    from dataio.dataset import DatasetError

    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError):
        train(tiny_train_config(steps=2), tmp_path / "empty", tmp_path / "run", log=lambda s: None)
    assert not (tmp_path / "run").exists()


def test_a_command_target_model_commands_past_the_state_it_reaches(tmp_path):
    """Demonstrations whose commands on one DoF run 0.3 past the states they reach (a press): trained with
    [data] target = "command" the model's output there runs ~0.3 past the next state; with "state" it does not."""
    import numpy as np

    from msarnn.data import full_sequences, load_episodes, model_motors

    folder = offset_commands(write_synthetic_dataset(tmp_path / "d", n=2, T=10), 0.3, 5)
    gaps = {}
    for target in ("state", "command"):
        cfg = tiny_train_config(steps=120, lr=1e-2, warmup_steps=0)
        cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, val_fraction=0.0, brightness=0.0, contrast=0.0,
                                                                color=0.0, shift_px=0, target=target),
                                  run=dataclasses.replace(cfg.run, checkpoint_every=1000, log_every=50))
        result = train(cfg, folder, tmp_path / target, log=quiet)
        ck = load_checkpoint(result.checkpoint)
        assert ck.meta["train_config"]["data"]["target"] == target        # recorded in the checkpoint
        model = ck.build_model("cpu").eval()
        data = load_episodes(folder, cfg.model.image_height, cfg.model.image_width)
        data.motor = model_motors(data.motor, cfg.data.base_frame)
        batch = next(full_sequences(data, [0, 1], ck.normalizer, batch_size=2))   # the states as input and target
        with torch.no_grad():
            out, _ = model(batch.left, batch.right, batch.motor_in)
        pred = out.pred_motor[:, :-1, 5] * float(ck.normalizer.std[5])
        reached = batch.motor[:, 1:, 5] * float(ck.normalizer.std[5])
        gaps[target] = float((pred - reached).mean())
    assert abs(gaps["state"]) < 0.05 and 0.15 < gaps["command"] < 0.4, gaps
