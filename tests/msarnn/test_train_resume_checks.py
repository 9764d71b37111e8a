"""Training resumes only what it trained (the same data, or refused) and Ctrl-C keeps the steps done
(a checkpoint at the step it stopped after, and the exact command that resumes)."""
from __future__ import annotations

import os
import signal

import pytest
from conftest import tiny_train_config, write_synthetic_dataset

from msarnn.checkpoint import CheckpointError, load_checkpoint, step_checkpoints
from msarnn.interrupts import Interrupted, interrupt_message
from msarnn.train import train

quiet = lambda msg: None  # noqa: E731


def test_a_run_refuses_to_resume_on_another_dataset_naming_both(dataset_dir, tmp_path):
    run = tmp_path / "run"
    train(tiny_train_config(steps=2), dataset_dir, run, log=quiet)
    fp = load_checkpoint(run).meta["data"]["fingerprint"]
    assert fp.startswith("sha256:")
    other = write_synthetic_dataset(tmp_path / "other", n=4, T=13)   # same names, other bytes
    with pytest.raises(CheckpointError) as e:
        train(tiny_train_config(steps=4), other, run, log=quiet)
    msg = str(e.value)
    assert "\n" not in msg and "cannot resume on other data" in msg and str(dataset_dir) in msg and str(other) in msg
    assert fp in msg and [p.name for p in step_checkpoints(run)] == ["step_00000002"]  # nothing trained on it
    res = train(tiny_train_config(steps=4), dataset_dir, run, log=quiet)  # the same data resumes
    assert res.resumed_from == 2 and res.steps == 4


def test_ctrl_c_finishes_the_step_saves_a_checkpoint_and_says_how_to_resume(dataset_dir, tmp_path):
    run = tmp_path / "run"
    lines = []

    def press_ctrl_c(step, metrics):
        if step == 2:  # pressed while step 3 runs; checkpoints come every 2 steps, so step 3 would be lost
            os.kill(os.getpid(), signal.SIGINT)

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(Interrupted) as e:
        train(tiny_train_config(steps=7), dataset_dir, run, on_step=press_ctrl_c, log=lines.append)
    assert signal.getsignal(signal.SIGINT) is before  # the handler is given back
    assert step_checkpoints(run)[-1].name == "step_00000003"
    assert "saved" in e.value.detail and "step_00000003" in e.value.detail
    assert any("Ctrl-C: finishing this step" in line for line in lines)
    res = train(tiny_train_config(steps=7), dataset_dir, run, log=quiet)
    assert res.resumed_from == 3


def test_an_error_in_the_loop_gives_the_ctrl_c_handler_back(dataset_dir, tmp_path):
    def fail(step, metrics):
        raise RuntimeError("boom")

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(RuntimeError):
        train(tiny_train_config(steps=4), dataset_dir, tmp_path / "run", on_step=fail, log=quiet)
    assert signal.getsignal(signal.SIGINT) is before


def test_the_interrupt_message_states_the_exact_resume_command(tmp_path):
    sweep = interrupt_message("sweep", ["sweep", "s.toml", "--out", "runs/x", "--overwrite"])
    assert sweep.endswith("resume with: msarnn sweep s.toml --out runs/x --resume")
    assert interrupt_message("eval", ["eval", "--out", "o", "--resume"]).endswith("msarnn eval --out o --resume")
    assert interrupt_message("collect", ["collect", "--out", "d d"]).endswith("resume with: msarnn collect --out 'd d'")
    fresh = interrupt_message("train", ["train", "--out", str(tmp_path)], out=str(tmp_path))
    assert "no checkpoint was saved yet" in fresh and "starts again from step 0" in fresh
    assert "does not resume" in interrupt_message("look", ["look", "--policy", "p"])
