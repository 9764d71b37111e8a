import pytest
import torch
from baseline_helpers import tiny_act

from msarnn.baselines.act import ACT, act_loss, sinusoid_2d


def _inputs(b=3, k=5):
    g = torch.Generator().manual_seed(0)
    return (torch.rand(b, 3, 16, 32, generator=g), torch.rand(b, 3, 16, 32, generator=g),
            torch.randn(b, 13, generator=g), torch.randn(b, k, 13, generator=g), torch.zeros(b, k, dtype=torch.bool))


def test_shapes_of_training_output_and_run_time_chunk():
    torch.manual_seed(0)
    model = ACT(tiny_act())
    left, right, state, actions, pad = _inputs()
    out = model(left, right, state, actions, pad)
    assert out.actions.shape == (3, 5, 13) and out.mu.shape == (3, 4) and out.logvar.shape == (3, 4)
    model.eval()
    assert model.predict(left, right, state).shape == (3, 5, 13)
    assert sinusoid_2d(2, 4, 16).shape == (8, 16)


def test_padded_targets_do_not_count_in_the_loss():
    torch.manual_seed(0)
    model = ACT(tiny_act()).eval()
    left, right, state, actions, pad = _inputs()
    pad[:, 3:] = True
    out = model(left, right, state, actions, pad, generator=torch.Generator().manual_seed(1))
    other = actions.clone()
    other[:, 3:] += 100.0
    a = act_loss(out, actions, pad, 10.0)["l1"]
    b = act_loss(out, other, pad, 10.0)["l1"]
    assert torch.allclose(a, b)


def test_loss_decreases_on_a_tiny_batch():
    torch.manual_seed(0)
    model = ACT(tiny_act(dropout=0.0))
    left, right, state, actions, pad = _inputs()
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    losses = []
    for i in range(60):
        terms = act_loss(model(left, right, state, actions, pad, generator=torch.Generator().manual_seed(i)),
                         actions, pad, 0.1)
        opt.zero_grad()
        terms["total"].backward()
        opt.step()
        losses.append(float(terms["l1"].detach()))
    assert sum(losses[-5:]) < 0.6 * sum(losses[:5])


def test_act_ap_freezes_the_msa_and_uses_2n_point_tokens():
    torch.manual_seed(0)
    model = ACT(tiny_act("act_ap"))
    assert not any(p.requires_grad for p in model.msa.parameters())
    model.train()
    assert not model.msa.training
    left, right, state, actions, pad = _inputs()
    points = model.attention_points(left, right)
    assert points.shape == (3, 6, 2) and float(points.min()) >= 0 and float(points.max()) <= 1
    tokens, pos = model.visual_tokens(left, right, points)
    assert tokens.shape == (3, 6, 16) and pos.shape == (1, 6, 16)
    out = model(left, right, state, actions, pad)
    out.actions.sum().backward()
    assert all(p.grad is None for p in model.msa.parameters())


@pytest.mark.parametrize("variant", ["act", "act_ap"])
def test_same_seed_same_weights(variant):
    def build(seed):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            return ACT(tiny_act(variant)).state_dict()
    a, b, c = build(1), build(1), build(2)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a if a[k].is_floating_point() and a[k].numel() > 1)
