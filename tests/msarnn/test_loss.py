import math

import numpy as np
import torch
from conftest import synthetic_episode, tiny_model_config

from msarnn.config import OptimConfig
from msarnn.data import episode_to_tensors
from msarnn.loss import alpha_at, msarnn_loss
from msarnn.model import MSARNN, SequenceOutput


def test_alpha_rises_geometrically_from_start_to_end_then_holds():
    o = OptimConfig(steps=1000, alpha_start=1e-4, alpha_end=0.1, alpha_ramp_fraction=0.5)
    values = [alpha_at(s, o) for s in range(0, 1001, 50)]
    assert math.isclose(values[0], 1e-4)
    assert all(b >= a for a, b in zip(values, values[1:]))
    assert math.isclose(alpha_at(250, o), math.sqrt(1e-4 * 0.1), rel_tol=1e-9)  # geometric midpoint
    assert alpha_at(500, o) == alpha_at(1000, o) == 0.1


def _out(B=2, T=5, N=3, D=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    r = lambda *s: torch.rand(*s, generator=g)  # noqa: E731
    return SequenceOutput(r(B, T, N, 2), r(B, T, N, 2), r(B, T, N, 2), r(B, T, N, 2), r(B, T, D)), r(B, T, D)


def test_loss_terms_match_the_papers_equations():
    out, motor = _out()
    terms = msarnn_loss(out, motor, None, alpha=0.3, smooth_weight=0.1)
    pm = out.pred_motor.numpy()
    m = motor.numpy()
    motor_mse = np.mean((pm[:, :-1] - m[:, 1:]) ** 2)
    smooth = np.mean((pm[:, 1:-1] - pm[:, :-2]) ** 2)
    lp = (np.mean((out.pred_left[:, :-1].numpy() - out.points_left[:, 1:].numpy()) ** 2)
          + np.mean((out.pred_right[:, :-1].numpy() - out.points_right[:, 1:].numpy()) ** 2))
    assert np.isclose(float(terms.motor), motor_mse, rtol=1e-5)
    assert np.isclose(float(terms.smooth), smooth, rtol=1e-5)
    assert np.isclose(float(terms.points), lp, rtol=1e-5)
    assert np.isclose(float(terms.total), motor_mse + 0.1 * smooth + 0.3 * lp, rtol=1e-5)


def test_mask_drops_padded_steps():
    out, motor = _out(B=2, T=6)
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, 4:] = False
    full = msarnn_loss(out, motor, mask)
    # Changing padded steps of sequence 1 must not change the loss.
    out.pred_motor[1, 3:] += 5.0
    out.points_left[1, 4:] += 5.0
    motor[1, 4:] -= 5.0
    again = msarnn_loss(out, motor, mask)
    # pred_motor[1, 3] predicts step 4 (padded) and is the later half of smoothing pair (2,3)... only pairs
    # whose target step is valid count: (pred 3 vs target 4) is out, smoothing (pred 3 − pred 2) targets step 4: out.
    assert torch.isclose(full.motor, again.motor) and torch.isclose(full.points, again.points)
    assert torch.isclose(full.smooth, again.smooth)


def test_gradients_of_lp_alone_reach_the_msa_parameters():
    torch.manual_seed(0)
    ep = synthetic_episode(5, T=6)  # a moving bright square: smooth, structured attention maps
    frames = episode_to_tensors(ep.left, ep.right, 16, 32).float() / 255
    model = MSARNN(tiny_model_config("msa"))
    out, _ = model(frames[None, :, 0], frames[None, :, 1], torch.zeros(1, 6, 13))
    terms = msarnn_loss(out, torch.zeros(1, 6, 13), None, alpha=1.0)
    terms.points.backward()  # L_p only
    enc = model.encoder
    for name, p in [("key conv", enc.key[0].weight), ("stage 1 conv", enc.stages[0][0].weight),
                    ("stage 3 conv", enc.stages[2][0].weight), ("query 2 conv", enc.queries[1][0].weight),
                    ("fusion BN", enc.fuse_norm.weight)]:
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, f"no L_p gradient reaches the {name}"
    # ... and, being bidirectional, it also trains the point predictor.
    assert model.hlstm.head_left.weight.grad.abs().sum() > 0


def test_with_pytorchs_default_gain_the_t_0001_softmax_is_one_hot_and_blocks_gradients():
    """Why attention_gain_init exists: with γ = 1 the encoder gets no gradient at all (fp32 underflow)."""
    torch.manual_seed(0)
    ep = synthetic_episode(5, T=6)
    frames = episode_to_tensors(ep.left, ep.right, 16, 32).float() / 255
    cfg = tiny_model_config("msa")
    model = MSARNN(type(cfg)(**{**cfg.__dict__, "attention_gain_init": 1.0}))
    out, _ = model(frames[None, :, 0], frames[None, :, 1], torch.zeros(1, 6, 13))
    msarnn_loss(out, torch.zeros(1, 6, 13), None, alpha=1.0).total.backward()
    assert model.encoder.key[0].weight.grad.abs().sum() == 0


def test_keypoint_term_ties_the_first_points_to_the_keypoints_and_skips_unknown_ones():
    from msarnn.loss import keypoint_loss

    out, motor = _out(B=2, T=4, N=3)
    kp = torch.stack([out.points_left[:, :, :2], out.points_right[:, :, :2]], 2).clone()   # (B, T, 2, K=2, 2)
    assert float(keypoint_loss(out, kp)) == 0.0                     # points exactly on their keypoints
    kp[..., 0] += 0.1
    assert np.isclose(float(keypoint_loss(out, kp)), 0.01, rtol=1e-5)
    kp2 = kp.clone()
    kp2[0, 1, 0, 0] = float("nan")                                   # unknown (behind the camera)
    kp2[1, 2, 1, 1] = torch.tensor([1.5, 0.5])                       # outside the frame
    kp2[0, 1, 0, 0] += 0.0
    assert np.isclose(float(keypoint_loss(out, kp2)), 0.01, rtol=1e-5)  # the skipped entries do not count
    terms = msarnn_loss(out, motor, None, keypoints=kp, keypoint_weight=2.0)
    base = msarnn_loss(out, motor, None)
    assert torch.isclose(terms.total, base.total + 2.0 * terms.keypoint)
    assert torch.isclose(msarnn_loss(out, motor, None, keypoints=kp).total, base.total)   # weight 0: logged only
    try:
        keypoint_loss(out, torch.zeros(2, 4, 2, 4, 2))
    except ValueError as e:
        assert "N=3" in str(e)
    else:
        raise AssertionError("more keypoints than attention points must be refused")


def test_keypoint_gradients_reach_the_encoder():
    from msarnn.loss import keypoint_loss

    torch.manual_seed(0)
    model = MSARNN(tiny_model_config())
    ep = synthetic_episode(1, T=4)
    frames = episode_to_tensors(ep.left, ep.right, 16, 32).float().div(255)[None]
    out, _ = model(frames[:, :, 0], frames[:, :, 1], torch.zeros(1, 4, 13))
    keypoint_loss(out, torch.full((1, 4, 2, 1, 2), 0.5)).backward()
    grad = model.encoder.stages[0][0].weight.grad
    assert grad is not None and float(grad.abs().sum()) > 0


def test_chunk_term_compares_the_head_with_the_next_h_targets_and_skips_padded_steps():
    from msarnn.loss import chunk_loss
    out, motor = _out(B=2, T=6, D=4)
    g = torch.Generator().manual_seed(3)
    out.pred_chunk = torch.rand(2, 6, 3, 4, generator=g)  # H = 3
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, 4:] = False
    pc, m = out.pred_chunk.numpy(), motor.numpy()
    sq, n = 0.0, 0
    for b in range(2):
        for t in range(6):
            for k in range(1, 4):
                if t + k < 6 and mask[b, t + k]:
                    sq += float(((pc[b, t, k - 1] - m[b, t + k]) ** 2).sum())
                    n += 4
    assert np.isclose(float(chunk_loss(out, motor, mask)), sq / n, rtol=1e-5)
    terms = msarnn_loss(out, motor, mask, alpha=0.0 + 1e-9, chunk_weight=2.0)
    plain = msarnn_loss(SequenceOutput(out.points_left, out.points_right, out.pred_left, out.pred_right, out.pred_motor),
                        motor, mask, alpha=1e-9)
    assert plain.chunk is None
    assert torch.isclose(terms.total, plain.total + 2.0 * terms.chunk)


def test_the_chunk_head_exists_only_when_asked_for_and_learns_the_future():
    from dataclasses import replace
    torch.manual_seed(0)
    base = tiny_model_config()
    assert not any(k.startswith("chunk_head") for k in MSARNN(base).state_dict())
    model = MSARNN(replace(base, chunk_horizon=4))
    ep = synthetic_episode(2, T=12)
    frames = episode_to_tensors(ep.left, ep.right, 16, 32).float().div(255)[None]
    left, right = frames[:, :, 0], frames[:, :, 1]
    motor = torch.from_numpy(np.asarray(ep.motor, dtype=np.float32))[None]
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(30):
        out, _ = model(left, right, motor)
        assert out.pred_chunk.shape == (1, 12, 4, base.motor_dim)
        terms = msarnn_loss(out, motor, None, chunk_weight=1.0)
        first = terms.chunk.item() if first is None else first
        opt.zero_grad()
        terms.total.backward()
        opt.step()
    assert terms.chunk.item() < 0.5 * first
