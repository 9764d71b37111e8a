"""The ONNX export of the policy step matches the torch policy, and runs without torch (onnxruntime)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from msarnn.checkpoint import save_checkpoint  # noqa: E402
from msarnn.config import ModelConfig  # noqa: E402
from msarnn.data import MotorNormalizer  # noqa: E402
from msarnn.model import MSARNN  # noqa: E402
from msarnn.onnx_export import OnnxPolicy, export_onnx  # noqa: E402
from msarnn.policy import MSARNNPolicy  # noqa: E402
from robot_hal.interface import Observation  # noqa: E402


def _checkpoint(tmp_path, variant="msa", base_repr="pose"):
    torch.manual_seed(0)
    model = MSARNN(ModelConfig(variant=variant, image_height=32, image_width=64, num_points=4, channels=(4, 8, 8),
                               strides=(1, 2, 2), point_hidden=8, motor_hidden=12))
    for m in model.modules():  # non-trivial BatchNorm statistics, so folding is exercised
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
    rng = np.random.default_rng(0)
    norm = MotorNormalizer(mean=rng.normal(size=13).astype(np.float32), std=rng.uniform(0.1, 1, 13).astype(np.float32),
                           base_frame="start", base_repr=base_repr)
    return save_checkpoint(tmp_path / "ckpt", model, norm, step=1, data={"task": "take_kettle"})


def _observations(n=20, seed=1):
    rng = np.random.default_rng(seed)
    motor = rng.normal(size=13) * 0.3
    out = []
    for t in range(n):
        motor = motor + rng.normal(size=13) * 0.02
        img_l = rng.integers(0, 256, size=(128, 256, 3), dtype=np.uint8)
        img_r = rng.integers(0, 256, size=(128, 256, 3), dtype=np.uint8)
        out.append(Observation(left=img_l, right=img_r, arm_position=motor[:9].copy(), arm_velocity=np.zeros(9),
                               base=motor[9:].copy(), base_velocity=np.zeros(4), timestamp=0.1 * t))
    return out


@pytest.mark.parametrize("variant, base_repr", [("msa", "pose"), ("sa", "pose"), ("mono", "pose"), ("msa", "velocity")])
def test_the_onnx_step_matches_the_torch_policy_over_an_episode(tmp_path, variant, base_repr):
    ckpt = _checkpoint(tmp_path, variant, base_repr)
    meta = export_onnx(ckpt, tmp_path / "p.onnx")
    assert meta["variant"] == variant and meta["task"] == "take_kettle"
    ref = MSARNNPolicy.from_checkpoint(ckpt, threads=None, bf16=False, warmup=False)
    onx = OnnxPolicy(tmp_path / "p.onnx")
    ref.reset()
    onx.reset()
    worst = 0.0
    for obs in _observations():
        a, b = ref.step(obs), onx.step(obs)
        worst = max(worst, float(np.abs(a.target - b.target).max()),
                    float(np.abs(a.info["points_left"] - b.info["points_left"]).max()))
    assert worst <= 1e-4


def test_the_onnx_policy_imports_no_torch(tmp_path):
    export_onnx(_checkpoint(tmp_path), tmp_path / "p.onnx")
    code = ("import sys; from msarnn.onnx_export import OnnxPolicy; p = OnnxPolicy(sys.argv[1]); "
            "assert 'torch' not in sys.modules, 'torch was imported'; print('ok')")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "p.onnx")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr


def test_a_foreign_onnx_file_is_refused(tmp_path):
    import onnx
    from onnx import TensorProto, helper

    g = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g",
                          [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    onnx.save(helper.make_model(g), str(tmp_path / "other.onnx"))
    with pytest.raises(ValueError, match="not an msarnn export"):
        OnnxPolicy(tmp_path / "other.onnx")


def test_cli_export_writes_the_file_and_refuses_to_overwrite(tmp_path, capsys):
    from msarnn.cli import main

    ckpt = _checkpoint(tmp_path)
    out = tmp_path / "p.onnx"
    assert main(["export", "--policy", str(ckpt), "--onnx", str(out)]) == 0 and out.exists()
    assert main(["export", "--policy", str(ckpt), "--onnx", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["export", "--policy", str(ckpt), "--onnx", str(tmp_path / "p.txt")]) == 2
    assert main(["export", "--policy", str(ckpt), "--onnx", str(out), "--overwrite"]) == 0
