import numpy as np
import pytest
import torch

from msarnn.attention import (MultistageSpatialAttention, SingleStageSpatialAttention, position_grid,
                              soft_argmax)


@pytest.mark.parametrize("seed", range(6))
def test_soft_argmax_finds_a_synthetic_peak_within_half_a_pixel(seed):
    """T = 0.001 on a unit-height peak over clutter: the soft-argmax lands on the peak's pixel."""
    rng = np.random.default_rng(seed)
    H, W, N = 24, 40, 3
    rows, cols = np.arange(H)[:, None], np.arange(W)[None, :]
    maps = 0.05 * rng.standard_normal((1, N, H, W)).astype(np.float32)  # clutter well below the peak
    true = rng.integers([0, 0], [H, W], size=(N, 2))                     # corners and edges included
    for n, (r, c) in enumerate(true):
        maps[0, n] += np.exp(-((rows - r) ** 2 + (cols - c) ** 2) / (2 * 1.5 ** 2))
    pts = soft_argmax(torch.from_numpy(maps), temperature=1e-3)[0].numpy()
    err_px = np.abs(pts * [H - 1, W - 1] - true)
    assert err_px.max() <= 0.5, err_px


@pytest.mark.parametrize("seed", range(6))
def test_soft_argmax_resolves_sub_pixel_peaks(seed):
    """A softer map (log of a Gaussian of 1.5 px, times T): the expectation recovers a sub-pixel centre."""
    rng = np.random.default_rng(seed)
    H, W, T = 24, 40, 1e-3
    rows, cols = np.arange(H)[:, None], np.arange(W)[None, :]
    r0, c0 = rng.uniform([5, 5], [H - 6, W - 6])
    logit = -((rows - r0) ** 2 + (cols - c0) ** 2) / (2 * 1.5 ** 2)
    pts = soft_argmax(torch.from_numpy((T * logit)[None, None].astype(np.float32)), temperature=T)[0, 0].numpy()
    err_px = np.abs(pts * [H - 1, W - 1] - [r0, c0])
    assert err_px.max() <= 0.05, err_px


def test_position_grid_is_the_papers_absolute_embedding():
    g = position_grid(5, 9).reshape(5, 9, 2)
    assert torch.allclose(g[3, 7], torch.tensor([3 / 4, 7 / 8]))
    assert g.min() == 0 and g.max() == 1


@pytest.mark.parametrize("cls", [MultistageSpatialAttention, SingleStageSpatialAttention])
def test_encoders_give_n_points_in_the_unit_square(cls):
    enc = cls(num_points=5, channels=(4, 8, 8), image_height=12, image_width=20)
    pts, maps = enc(torch.rand(3, 3, 12, 20), return_maps=True)
    assert pts.shape == (3, 5, 2) and maps.shape == (3, 5, 12, 20)
    assert pts.min() >= 0 and pts.max() <= 1


def test_msa_has_key_and_three_queries_and_sa_has_neither():
    msa = MultistageSpatialAttention(num_points=6, channels=(4, 8, 8), image_height=8, image_width=8)
    sa = SingleStageSpatialAttention(num_points=6, channels=(4, 8, 8), image_height=8, image_width=8)
    assert len(msa.queries) == 3 and msa.key[0].out_channels == 6
    assert [q[0].in_channels for q in msa.queries] == [4, 8, 8]
    assert not hasattr(sa, "key") and sa.head[0].in_channels == 8


def test_msa_map_is_the_normalized_mean_of_the_three_query_key_products():
    torch.manual_seed(0)
    enc = MultistageSpatialAttention(num_points=2, channels=(3, 4, 5), image_height=6, image_width=10).eval()
    x = torch.rand(2, 3, 6, 10)
    with torch.no_grad():
        key = enc.key(x)
        f1 = enc.stages[0](x)
        f2 = enc.stages[1](f1)
        f3 = enc.stages[2](f2)
        mean = sum(q(f) * key for q, f in zip(enc.queries, (f1, f2, f3))) / np.sqrt(60) / 3
        expected = enc.fuse_norm(mean)
        assert torch.allclose(enc.attention_map(x), expected, atol=1e-6)


def test_strided_stages_have_coarser_queries_upsampled_to_the_key_grid():
    import torch.nn.functional as F

    torch.manual_seed(0)
    enc = MultistageSpatialAttention(num_points=2, channels=(3, 4, 5), image_height=8, image_width=16,
                                     strides=(1, 2, 2)).eval()
    x = torch.rand(1, 3, 8, 16)
    with torch.no_grad():
        f1 = enc.stages[0](x)
        f2 = enc.stages[1](f1)
        f3 = enc.stages[2](f2)
        assert f1.shape[-2:] == (8, 16) and f2.shape[-2:] == (4, 8) and f3.shape[-2:] == (2, 4)
        key = enc.key(x)
        up = lambda q: F.interpolate(q, size=(8, 16), mode="bilinear", align_corners=False)  # noqa: E731
        mean = sum(up(q(f)) * key for q, f in zip(enc.queries, (f1, f2, f3))) / np.sqrt(128) / 3
        assert torch.allclose(enc.attention_map(x), enc.fuse_norm(mean), atol=1e-6)


def test_bf16_autocast_keeps_points_close_to_float32():
    torch.manual_seed(1)
    enc = MultistageSpatialAttention(num_points=4, channels=(4, 8, 8), image_height=16, image_width=32).eval()
    x = torch.rand(2, 3, 16, 32)
    with torch.no_grad():
        p32 = enc(x)
        enc.bf16 = True
        p16 = enc(x)
    assert p16.dtype == torch.float32
    assert (p16 - p32).abs().max() < 0.1  # a tenth of the image at most, typically far less


def test_wrong_image_size_is_a_clear_error():
    enc = MultistageSpatialAttention(image_height=16, image_width=32)
    with pytest.raises(ValueError, match="built for 16×32"):
        enc(torch.rand(1, 3, 32, 64))


@pytest.mark.parametrize("strides", [(1, 1, 1), (1, 2, 2)])
@pytest.mark.parametrize("cls", [MultistageSpatialAttention, SingleStageSpatialAttention])
def test_folded_inference_encoder_computes_the_same_points(cls, strides):
    from msarnn.attention import FoldedSpatialAttention

    torch.manual_seed(2)
    enc = cls(num_points=4, channels=(4, 8, 8), image_height=16, image_width=32, strides=strides)
    with torch.no_grad():
        for _ in range(3):
            enc(torch.rand(4, 3, 16, 32))  # non-trivial running statistics
    enc.eval()
    x = torch.rand(3, 3, 16, 32)
    folded = FoldedSpatialAttention(enc)
    with torch.no_grad():
        assert torch.allclose(folded(x), enc(x), atol=1e-5)
    with pytest.raises(ValueError, match="eval mode"):
        FoldedSpatialAttention(enc.train())
