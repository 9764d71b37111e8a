"""scripts/far_points.py: attention points on real far frames against the near frame zoomed as training zooms it."""
import numpy as np
import pytest
import torch
from script_module import load_script

from msarnn.augment import zoom_out
from msarnn.checkpoint import save_checkpoint
from msarnn.config import ModelConfig
from msarnn.data import MotorNormalizer
from msarnn.model import MSARNN
from msarnn.policy import MSARNNPolicy


def test_the_scale_about_a_focus_is_recovered_and_the_nearest_point_is_measured_in_camera_pixels():
    fp = load_script("far_points")
    focus = np.array([-0.34, 0.5])
    near = np.array([[0.42, 0.52], [0.45, 0.30]])
    assert fp.fit_scale(near, focus + 0.62 * (near - focus), focus) == pytest.approx(0.62)
    pixels = np.array([128.0, 256.0])
    pts = np.array([[0.5, 0.5], [0.1, 0.1]])
    assert fp.nearest_px(pts, np.array([0.5, 0.5 + 3 / 256]), pixels) == pytest.approx(3.0)


def _scene(rng, h=32, w=64):
    img = rng.integers(20, 60, size=(h, w, 3)).astype(np.uint8)
    img[10:16, 28:36] = (40, 80, 220)          # the object
    return img


def test_a_far_frame_that_is_the_zoomed_near_frame_scores_as_the_zoom_and_another_does_not(tmp_path):
    """The probe's two columns agree exactly when the real far view is what the zoom predicts (any model), and
    part when it is not — the comparison that found retrieve_clothing's far encoders pointing at the gripper."""
    fp = load_script("far_points")
    torch.manual_seed(0)
    cfg = ModelConfig(variant="msa", image_height=32, image_width=64, num_points=3, channels=(4, 8, 8),
                      point_hidden=12, motor_hidden=16)
    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32))
    policy = MSARNNPolicy.from_checkpoint(save_checkpoint(tmp_path / "ck", MSARNN(cfg).eval(), norm, step=1),
                                          threads=None, warmup=False)
    rng = np.random.default_rng(0)
    focus = (-0.34, 0.5)
    drive = np.array([focus, focus])
    near = _scene(rng)
    kp_near = np.array([[[0.4, 0.5]], [[0.4, 0.5]]])                               # (2, K=1, 2)
    scale = 0.6
    frames = torch.from_numpy(near).permute(2, 0, 1).float().div(255.0)[None, None].expand(1, 2, 3, 32, 64)
    zf, kp_far = zoom_out(frames.contiguous(), scale, kp_near[None].astype(np.float32), focus)
    far, kp_far = (zf[0, 0].permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8), kp_far[0]
    body = np.zeros((2, 32, 64), bool)
    views = {(0, 0.5): (near, near, kp_near, drive, body), (0, 1.5): (far, far, kp_far, drive, body)}
    figs = fp.probe(policy, views, [0], 0.5, [1.5], focus)[1.5]
    assert figs["real"][0] == pytest.approx(figs["zoomed"][0], abs=0.6)      # the uint8 round trip of the far frame
    assert figs["kept"][0] == pytest.approx(figs["zoomed"][0], abs=1e-4)     # no body: nothing kept in place
    views[(0, 1.5)] = (_scene(np.random.default_rng(5))[:, ::-1].copy(), near, kp_far, drive, body)
    other = fp.probe(policy, views, [0], 0.5, [1.5], focus)[1.5]
    assert other["zoomed"] == figs["zoomed"] and other["real"] != figs["real"]


def test_bad_arguments_are_one_line_errors(capsys):
    fp = load_script("far_points")
    for argv, msg in ((["--task", "nope", "--policy", "x"], "allowed ['open_microwave'"),
                      (["--task", "take_kettle", "--policy", "x", "--distances", "0.4"], "must all be greater than"),
                      (["--task", "take_kettle", "--policy", "/no/such/run"], "--policy /no/such/run")):
        with pytest.raises(SystemExit):
            fp.main(argv)
        assert msg in capsys.readouterr().err
