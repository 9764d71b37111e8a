import pytest
import torch
from conftest import tiny_model_config

from msarnn.attention import MultistageSpatialAttention, SingleStageSpatialAttention, _SpatialAttentionBase
from msarnn.hlstm import HierarchicalLSTM
from msarnn.model import MSARNN


def _inputs(B=2, T=5, H=16, W=32, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(B, T, 3, H, W, generator=g), torch.rand(B, T, 3, H, W, generator=g),
            torch.randn(B, T, 13, generator=g))


def test_shapes_of_a_sequence_pass():
    model = MSARNN(tiny_model_config())
    out, state = model(*_inputs())
    assert out.points_left.shape == out.points_right.shape == out.pred_left.shape == (2, 5, 3, 2)
    assert out.pred_motor.shape == (2, 5, 13)
    assert state.h_high.shape == (2, 2 * 12 + 16)


@pytest.mark.parametrize("variant,cls", [("msa", MultistageSpatialAttention), ("sa", SingleStageSpatialAttention),
                                         ("mono", MultistageSpatialAttention)])
def test_one_weight_shared_encoder_serves_both_eyes(variant, cls):
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config(variant)).eval()
    encoders = [m for m in model.modules() if isinstance(m, _SpatialAttentionBase)]
    assert len(encoders) == 1 and isinstance(encoders[0], cls)
    left, right, _ = _inputs(B=1, T=1)
    left, right = left[:, 0], right[:, 0]
    with torch.no_grad():
        pl0, pr0 = model.extract_points(left, right)
        # Perturb one parameter of the (single) encoder: both eyes' points must move.
        conv = model.encoder.stages[0][0]
        conv.weight.add_(torch.randn_like(conv.weight))
        pl1, pr1 = model.extract_points(left, right)
    assert not torch.allclose(pl0, pl1) and not torch.allclose(pr0, pr1)


def test_stereo_eyes_differ_but_mono_sees_the_left_image_twice():
    torch.manual_seed(0)
    left, right, motor = _inputs(B=1, T=3)
    seen = []
    for variant in ("msa", "mono"):
        model = MSARNN(tiny_model_config(variant)).eval()
        frames = []
        hook = model.encoder.register_forward_pre_hook(lambda mod, args: frames.append(args[0].clone()))
        with torch.no_grad():
            out, _ = model(left, right, motor)
        hook.remove()
        x = frames[0]
        m = x.shape[0] // 2
        seen.append((x[:m], x[m:], out))
    (l_s, r_s, out_s), (l_m, r_m, out_m) = seen
    assert torch.equal(l_s, left[0]) and torch.equal(r_s, right[0])
    assert x.shape[0] == left.shape[1] and torch.equal(x, left[0])  # mono: the left frames only, encoded once
    assert torch.equal(out_m.points_left, out_m.points_right)
    assert not torch.allclose(out_s.points_left, out_s.points_right)


def test_mono_encoding_once_equals_encoding_the_left_image_twice_with_gradients():
    """The shortcut must not change the ablation: same points and same parameter gradients (train
    mode, BatchNorm batch statistics) as feeding [left, left] through the shared encoder."""
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config("mono")).train()
    left, _, _ = _inputs(B=4, T=1)
    left = left[:, 0]
    pl, pr = model.extract_points(left, torch.zeros_like(left))
    (pl.square().sum() + 2 * pr.sum()).backward()
    fast = {n: p.grad.clone() for n, p in model.encoder.named_parameters() if p.grad is not None}
    model.zero_grad()
    both = model.encoder(torch.cat([left, left]))
    ref_l, ref_r = both[:4], both[4:]
    (ref_l.square().sum() + 2 * ref_r.sum()).backward()
    assert torch.allclose(pl, ref_l, atol=1e-6) and torch.allclose(pr, ref_r, atol=1e-6)
    names = sorted(fast)
    g_fast = torch.cat([fast[n].flatten() for n in names])
    g_ref = torch.cat([dict(model.encoder.named_parameters())[n].grad.flatten() for n in names])
    assert (g_fast - g_ref).norm() <= 1e-4 * g_ref.norm()  # float summation order only


def test_high_level_output_cells_become_the_low_level_cells():
    torch.manual_seed(0)
    hl = HierarchicalLSTM(num_points=3, motor_dim=13, point_hidden=4, motor_hidden=5)
    high_out = {}
    low_in = {}

    def capture_high(mod, args, out):
        high_out["input"], high_out["state"], high_out["out"] = args[0].clone(), args[1], out

    def capture_low(name):
        def hook(mod, args):
            low_in[name] = args[1][1].clone()  # the cell state handed to the low-level LSTM
        return hook

    hl.lstm_high.register_forward_hook(capture_high)
    for name in ("lstm_left", "lstm_right", "lstm_motor"):
        getattr(hl, name).register_forward_pre_hook(capture_low(name))
    state = hl.initial_state(2)
    p = torch.rand(2, 3, 2)
    _, _, _, state = hl.step(p, p, torch.randn(2, 13), state)
    c_high = high_out["out"][1]
    # The high-level LSTM read the concatenated low-level cells (as input and as its cell state) ...
    assert torch.equal(high_out["input"], high_out["state"][1])
    # ... and its output cell state, split l | r | j, is the new low-level cells.
    assert torch.equal(torch.cat([state.c_left, state.c_right, state.c_motor], -1), c_high)
    assert torch.equal(state.h_high, high_out["out"][0])
    _ = hl.step(p, p, torch.randn(2, 13), state)
    assert torch.equal(low_in["lstm_left"], c_high[:, :4])
    assert torch.equal(low_in["lstm_right"], c_high[:, 4:8])
    assert torch.equal(low_in["lstm_motor"], c_high[:, 8:])


def test_step_by_step_equals_the_sequence_pass():
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config()).eval()
    left, right, motor = _inputs(B=2, T=4)
    with torch.no_grad():
        out, _ = model(left, right, motor)
        state = None
        for t in range(4):
            s, state = model.step(left[:, t], right[:, t], motor[:, t], state)
            assert torch.allclose(s.pred_motor, out.pred_motor[:, t], atol=1e-6)
            assert torch.allclose(s.pred_left, out.pred_left[:, t], atol=1e-6)
            assert torch.allclose(s.points_right, out.points_right[:, t], atol=1e-6)


def test_uint8_images_are_scaled_like_float_images():
    torch.manual_seed(0)
    model = MSARNN(tiny_model_config()).eval()
    left, right, motor = _inputs(B=1, T=2)
    l8, r8 = (left * 255).round().to(torch.uint8), (right * 255).round().to(torch.uint8)
    with torch.no_grad():
        a, _ = model(l8, r8, motor)
        b, _ = model(l8.float() / 255, r8.float() / 255, motor)
    assert torch.allclose(a.pred_motor, b.pred_motor)
