import math

import torch
from baseline_helpers import tiny_dp

from msarnn.baselines.diffusion import NoiseSchedule, cosine_betas
from msarnn.baselines.dp import DiffusionPolicyModel
from msarnn.baselines.unet1d import ConditionalUnet1D


def test_unet_keeps_the_sequence_shape():
    net = ConditionalUnet1D(13, 10, down_dims=(8, 16, 32), step_embed_dim=8, n_groups=4)
    x = torch.randn(2, 16, 13)
    assert net(x, torch.tensor([0, 5]), torch.randn(2, 10)).shape == (2, 16, 13)


def test_schedule_goes_from_data_to_noise():
    betas = cosine_betas(100)
    assert betas.shape == (100,) and float(betas.max()) <= 0.999 and bool((betas > 0).all())
    s = NoiseSchedule(100)
    assert float(s.alphas_cumprod[0]) > 0.99 and float(s.alphas_cumprod[-1]) < 1e-3
    assert s.ddim_timesteps(10) == [90, 80, 70, 60, 50, 40, 30, 20, 10, 0]


def test_ddim_with_the_true_noise_recovers_the_data():
    """With an oracle ε (the noise that produced x_t from x0), DDIM lands on x0."""
    s = NoiseSchedule(100)
    x0 = torch.randn(2, 8, 3)
    g = torch.Generator().manual_seed(0)
    first = torch.randn((2, 8, 3), generator=torch.Generator().manual_seed(0))
    a_T = float(s.alphas_cumprod[90])
    # the sampler starts from x_T = first; the ε consistent with x0 at every step:
    eps_fn = lambda x, t: (x - math.sqrt(float(s.alphas_cumprod[int(t[0])])) * x0) / math.sqrt(1 - float(s.alphas_cumprod[int(t[0])]))  # noqa: E731
    out = s.ddim_sample(eps_fn, (2, 8, 3), steps=10, generator=g)
    assert torch.allclose(out, x0, atol=1e-4)
    assert a_T < 0.1 and first.shape == out.shape


def test_shapes_loss_and_sample():
    torch.manual_seed(0)
    model = DiffusionPolicyModel(tiny_dp())
    left, right = torch.rand(3, 2, 3, 16, 32), torch.rand(3, 2, 3, 16, 32)
    state, actions = torch.randn(3, 2, 13), torch.randn(3, 4, 13)
    assert model.condition(left, right, state).shape == (3, 2 * (2 * 8 + 13))
    assert model.loss(left, right, state, actions, generator=torch.Generator().manual_seed(0))["total"].ndim == 0
    model.eval()
    a = model.sample(left, right, state, generator=torch.Generator().manual_seed(4))
    b = model.sample(left, right, state, generator=torch.Generator().manual_seed(4))
    assert a.shape == (3, 4, 13) and torch.equal(a, b)


def test_loss_decreases_on_a_tiny_batch():
    torch.manual_seed(0)
    model = DiffusionPolicyModel(tiny_dp())
    left, right = torch.rand(4, 2, 3, 16, 32), torch.rand(4, 2, 3, 16, 32)
    state, actions = torch.randn(4, 2, 13), torch.randn(4, 4, 13)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)

    def fixed_noise_loss():
        with torch.no_grad():
            return sum(float(model.loss(left, right, state, actions, generator=torch.Generator().manual_seed(k))["total"])
                       for k in range(5))

    before = fixed_noise_loss()
    for i in range(40):
        loss = model.loss(left, right, state, actions, generator=torch.Generator().manual_seed(i % 5))["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert fixed_noise_loss() < 0.85 * before
