"""Spatial attention encoders: multistage (MSA, the paper's §III-A) and single-stage (SA, SARNN).

Both map a batch of RGB images to N attention points:

    enc = MultistageSpatialAttention(num_points=6, channels=(16, 32, 32), temperature=1e-3)
    points = enc(images)            # images (B, 3, H, W) float in [0, 1] -> points (B, N, 2)
    points, maps = enc(images, return_maps=True)   # maps (B, N, H, W): the fused map A_fused

Point convention (used everywhere in msarnn): (row, col) normalized to [0, 1],
row = h/(H-1) from the top edge, col = w/(W-1) from the left edge — the absolute positional
embedding PE_{h,w} of the paper's eq. (3). It is resolution-free: a point learned at 32×64 input
names the same place in a 128×256 image.

MSA (paper eq. 1-4):
    Key  K   = BN(Conv1x1(I))                              (B, N, H, W), I the input image
    stage s  F_s = ReLU(BN(Conv3x3(F_{s-1}))), F_0 = I     s = 1..3, stride σ_s, padding 1
    Query Q_s = Up(BN(Conv1x1(F_s)))                       (B, N, H, W); Up = bilinear to H×W (identity if σ = 1)
    map   A_s = Q_s ⊙ K / sqrt(H·W)
    fused A   = BN((A_1 + A_2 + A_3) / 3)
    P[n]      = Σ_{h,w} softmax_{h,w}(A[n] / T) · PE_{h,w}

Choices where the paper is ambiguous (also in docs/model.md):
  * "Query · Key" is read as the channel-wise (Hadamard) product: channel n of Query meets channel
    n of Key at every pixel, giving one map per attention point. (A sum over channels would give
    one map, an outer product over pixels an (HW)×(HW) matrix; neither yields N maps of H×W.)
  * The common spatial resolution is the input's (the Key's): PE uses H_img, W_img exactly as
    eq. (3). With the default strides (1, 1, 1) every stage keeps H×W and the stages differ in
    receptive field (3, 5, 7 px). The paper also says the stages extract features "at multiple
    scales"; `strides` (ModelConfig) lets stages downsample (e.g. (1, 2, 2): H×W, H/2×W/2, H/4×W/4),
    and each Query is then upsampled bilinearly to H×W before meeting the Key. The full-resolution
    Key keeps the localization; the coarse Queries say what to look for. The CPU recipe uses
    (1, 2, 2) because full-resolution feature maps dominate the training cost (docs/model.md).
  * The 3×3 convolutions pad by replicating the edge pixels (`padding_mode`, ModelConfig.padding),
    not with zeros: zero padding makes the border pixels' features differ from the interior, and
    in training runs 4 of 6 attention points settled on the image border and never moved (SARNN
    avoids the artifact with unpadded convolutions, which would break the alignment with the Key).
  * Convolutions feeding a BatchNorm have no bias (the BN shift makes it redundant).
  * The affine weight γ of the map's final BatchNorm (MSA: the fusion BN; SA: the head's BN) starts
    at `gain_init` instead of PyTorch's 1. The logits are γ·Â/T with Â of unit variance, so with
    γ = 1 and T = 0.001 neighbouring pixels differ by hundreds of logits, the softmax is one-hot in
    float32 and *no* gradient reaches the encoder (tests/msarnn/test_loss.py shows it). Starting γ
    small (default 0.01: logits of unit-variance scale ×10) keeps the soft-argmax soft enough to
    learn from; γ is learned, so the map can sharpen itself. T stays the paper's 0.001.
  * The attention head (product, fusion BN, softmax) always runs in float32, even under bf16
    autocast: with T = 0.001 a bf16 logit would be quantized in steps of ~16 and the soft-argmax
    would lose its sub-pixel gradient.

SA (ablation, SARNN-style): the same three CNN stages; the attention map comes from the final
stage only, A = Up(BN(Conv1x1(F_3))), with no Key and no fusion. Softmax and soft-argmax are shared.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def position_grid(height: int, width: int) -> torch.Tensor:
    """(H·W, 2) float32 table of PE_{h,w} = (h/(H-1), w/(W-1)), rows in row-major pixel order."""
    rows = torch.linspace(0.0, 1.0, height) if height > 1 else torch.zeros(1)
    cols = torch.linspace(0.0, 1.0, width) if width > 1 else torch.zeros(1)
    grid = torch.stack(torch.meshgrid(rows, cols, indexing="ij"), dim=-1)  # (H, W, 2)
    return grid.reshape(height * width, 2)


def soft_argmax(maps: torch.Tensor, temperature: float, grid: torch.Tensor | None = None) -> torch.Tensor:
    """Expected position under softmax(maps / T) over each H×W map.

    maps: (B, N, H, W) any float dtype (computed in float32). grid: optional (H·W, 2) from
    `position_grid`. Returns (B, N, 2) float32 (row, col) in [0, 1].
    """
    b, n, h, w = maps.shape
    if grid is None:
        grid = position_grid(h, w).to(maps.device)
    logits = maps.float().reshape(b, n, h * w) / temperature
    weights = torch.softmax(logits, dim=-1)
    return weights @ grid


def replicate_pad1(x: torch.Tensor) -> torch.Tensor:
    """Pad (B, C, H, W) by one edge-replicated pixel on every side, with slices and concatenation.

    The same values as F.pad(x, (1, 1, 1, 1), mode="replicate"), built from ops whose backward
    torch.compile (inductor, CPU) lowers correctly: its replication_pad2d backward asserted on a
    stride mismatch (torch 2.13), which blocked compiling the training step."""
    x = torch.cat([x[:, :, :1], x, x[:, :, -1:]], dim=2)
    return torch.cat([x[:, :, :, :1], x, x[:, :, :, -1:]], dim=3)


class _Conv2d(nn.Conv2d):
    """nn.Conv2d whose "replicate" padding (of 1 pixel) goes through `replicate_pad1`; same parameters."""

    def _conv_forward(self, input, weight, bias):  # noqa: A002 - torch's signature
        if self.padding_mode == "replicate" and self.padding == (1, 1):
            return F.conv2d(replicate_pad1(input), weight, bias, self.stride, 0, self.dilation, self.groups)
        return super()._conv_forward(input, weight, bias)


def _conv_stage(c_in: int, c_out: int, stride: int = 1, padding_mode: str = "replicate") -> nn.Sequential:
    """3×3 conv (padding 1, so stride 1 keeps H×W) + BatchNorm2d + ReLU."""
    return nn.Sequential(
        _Conv2d(c_in, c_out, kernel_size=3, stride=stride, padding=1, padding_mode=padding_mode, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


def _upsample(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinear resize of a (B, N, h, w) map to `size` (no-op when it already has that size)."""
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


def _projection(c_in: int, n: int) -> nn.Sequential:
    """1×1 conv to N channels + BatchNorm2d (the paper's Query/Key 'linear channel projection')."""
    return nn.Sequential(nn.Conv2d(c_in, n, kernel_size=1, bias=False), nn.BatchNorm2d(n))


class _SpatialAttentionBase(nn.Module):
    """Shared parts: the three CNN stages, the PE grid buffer, the softmax, bf16 switch."""

    def __init__(self, num_points: int, channels: tuple[int, ...], temperature: float,
                 image_height: int, image_width: int, gain_init: float, strides: tuple[int, ...] = (1, 1, 1),
                 padding_mode: str = "replicate"):
        super().__init__()
        self.gain_init = float(gain_init)
        if len(channels) != 3 or len(strides) != 3:
            raise ValueError(f"three CNN stages expected, got channels={channels}, strides={strides}")
        self.num_points = num_points
        self.temperature = float(temperature)
        self.image_size = (image_height, image_width)
        self.strides = tuple(int(v) for v in strides)
        c = (3, *channels)
        self.stages = nn.ModuleList(_conv_stage(c[i], c[i + 1], self.strides[i], padding_mode) for i in range(3))
        self.register_buffer("grid", position_grid(image_height, image_width), persistent=False)
        # Runtime switch, not architecture: bf16 autocast around the CNN stages (CPU: AMX/AVX512-BF16).
        self.bf16 = False

    def _check(self, images: torch.Tensor) -> None:
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"images must be (B, 3, H, W), got {tuple(images.shape)}")
        if tuple(images.shape[-2:]) != self.image_size:
            raise ValueError(f"images are {images.shape[-2]}×{images.shape[-1]} but this encoder was built "
                             f"for {self.image_size[0]}×{self.image_size[1]} (resize with msarnn.data.resize_images)")

    def _features(self, images: torch.Tensor) -> list[torch.Tensor]:
        feats = []
        # channels_last (NHWC) is oneDNN's fast layout for these convolutions on the CPU: measured
        # 1.6× faster than NCHW in fp32 and 2.2× in bf16 (3×3 conv fwd+bwd, 32 channels, 32×64).
        x = images.contiguous(memory_format=torch.channels_last)
        with torch.autocast(images.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            for stage in self.stages:
                x = stage(x)
                feats.append(x)
        return feats

    def attention_map(self, images: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def forward(self, images: torch.Tensor, return_maps: bool = False):
        self._check(images)
        maps = self.attention_map(images)
        points = soft_argmax(maps, self.temperature, self.grid)
        return (points, maps) if return_maps else points


class MultistageSpatialAttention(_SpatialAttentionBase):
    """MSA: Key from the image, a Query per CNN stage, averaged Q⊙K maps, BN, soft-argmax."""

    def __init__(self, num_points: int = 6, channels: tuple[int, ...] = (16, 32, 32), temperature: float = 1e-3,
                 image_height: int = 128, image_width: int = 256, gain_init: float = 0.01,
                 strides: tuple[int, ...] = (1, 1, 1), padding_mode: str = "replicate"):
        super().__init__(num_points, channels, temperature, image_height, image_width, gain_init, strides,
                         padding_mode)
        self.key = _projection(3, num_points)
        self.queries = nn.ModuleList(_projection(c, num_points) for c in channels)
        self.fuse_norm = nn.BatchNorm2d(num_points)
        nn.init.constant_(self.fuse_norm.weight, self.gain_init)

    def attention_map(self, images: torch.Tensor) -> torch.Tensor:
        feats = self._features(images)
        h, w = images.shape[-2:]
        scale = 1.0 / math.sqrt(h * w)
        # Projections and products in float32 (see the module docstring).
        key = self.key(images.float())
        # (1/3) Σ_s (Q_s ⊙ K) computed as K ⊙ (1/3) Σ_s Q_s: the same value, two fewer full-size products.
        queries = sum(_upsample(query(feat.float()), (h, w)) for feat, query in zip(feats, self.queries))
        return self.fuse_norm(queries * key * (scale / len(feats)))


class SingleStageSpatialAttention(_SpatialAttentionBase):
    """SA ablation (SARNN): the attention map is BN(Conv1x1(final stage)); no Key, no fusion."""

    def __init__(self, num_points: int = 6, channels: tuple[int, ...] = (16, 32, 32), temperature: float = 1e-3,
                 image_height: int = 128, image_width: int = 256, gain_init: float = 0.01,
                 strides: tuple[int, ...] = (1, 1, 1), padding_mode: str = "replicate"):
        super().__init__(num_points, channels, temperature, image_height, image_width, gain_init, strides,
                         padding_mode)
        self.head = _projection(channels[-1], num_points)
        nn.init.constant_(self.head[1].weight, self.gain_init)

    def attention_map(self, images: torch.Tensor) -> torch.Tensor:
        feats = self._features(images)
        return _upsample(self.head(feats[-1].float()), tuple(images.shape[-2:]))


class FoldedSpatialAttention(nn.Module):
    """Inference-only twin of a trained encoder in eval mode: BatchNorm folded into the convolutions.

    folded = FoldedSpatialAttention(encoder.eval())     # copies; later changes to `encoder` are not seen
    points = folded(images)                             # same contract as encoder(images)

    Same function as `encoder.eval()` up to float rounding: each conv+BN becomes one conv with bias,
    the 1×1 Key/Query projections + BN become matmuls on the channels-last (NHWC) features, and the
    map's final BN becomes a per-channel affine. Measured ~2× faster than the eval-mode module at
    batch 1 on one CPU thread (benchmarks/bench_policy.py): BatchNorm passes are memory-bound there
    and 1×1 convolutions on channels-last input fall back to a slow kernel.
    """

    def __init__(self, encoder: _SpatialAttentionBase):
        super().__init__()
        from torch.nn.utils.fusion import fuse_conv_bn_eval

        if encoder.training:
            raise ValueError("fold an encoder in eval mode (its BatchNorm running statistics are used)")
        self.temperature = encoder.temperature
        self.image_size = encoder.image_size
        self.bf16 = encoder.bf16
        self.multistage = isinstance(encoder, MultistageSpatialAttention)
        self.stages = nn.ModuleList(
            nn.Sequential(fuse_conv_bn_eval(s[0], s[1]), nn.ReLU(inplace=True)) for s in encoder.stages)
        self.register_buffer("grid", encoder.grid.clone(), persistent=False)

        def proj(seq: nn.Sequential) -> tuple[torch.Tensor, torch.Tensor]:
            conv, bn = seq[0], seq[1]
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            w = conv.weight.detach()[:, :, 0, 0] * scale[:, None]          # (N, C)
            b = (bn.bias - bn.running_mean * scale).detach()                # (N,)
            return w.t().contiguous(), b

        with torch.no_grad():
            if self.multistage:
                self.key_w, self.key_b = (nn.Parameter(t, requires_grad=False) for t in proj(encoder.key))
                qs = [proj(q) for q in encoder.queries]
                self.query_w = nn.ParameterList(nn.Parameter(w, requires_grad=False) for w, _ in qs)
                self.query_b = nn.ParameterList(nn.Parameter(b, requires_grad=False) for _, b in qs)
                norm = encoder.fuse_norm
            else:
                w, b = proj(encoder.head)
                self.query_w = nn.ParameterList([nn.Parameter(w, requires_grad=False)])
                self.query_b = nn.ParameterList([nn.Parameter(b, requires_grad=False)])
                norm = None
            if norm is not None:
                s = norm.weight / torch.sqrt(norm.running_var + norm.eps)
                self.register_buffer("map_scale", s.detach().clone())
                self.register_buffer("map_shift", (norm.bias - norm.running_mean * s).detach().clone())

    @torch.no_grad()
    def forward(self, images: torch.Tensor) -> torch.Tensor:
        b, _, h, w = images.shape
        if (h, w) != self.image_size:
            raise ValueError(f"images are {h}×{w} but this encoder was built for {self.image_size[0]}×{self.image_size[1]}")
        x = images.contiguous(memory_format=torch.channels_last)
        feats = []
        with torch.autocast(images.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            for stage in self.stages:
                x = stage(x)
                feats.append(x)
        nhwc = lambda t: t.permute(0, 2, 3, 1).float()  # noqa: E731  (a view for channels-last tensors)

        def project(f, wq, bq):  # 1×1 conv + folded BN as a matmul, then up to H×W: (B, H, W, N)
            q = nhwc(f) @ wq + bq
            if q.shape[1:3] != (h, w):
                q = _upsample(q.permute(0, 3, 1, 2), (h, w)).permute(0, 2, 3, 1)
            return q

        if self.multistage:
            key = nhwc(images) @ self.key_w + self.key_b                     # (B, H, W, N)
            q = sum(project(f, wq, bq) for f, wq, bq in zip(feats, self.query_w, self.query_b))
            maps = (q * key) * (1.0 / (3.0 * math.sqrt(h * w)))
            maps = maps * self.map_scale + self.map_shift
        else:
            maps = project(feats[-1], self.query_w[0], self.query_b[0])
        logits = maps.reshape(b, h * w, -1) / self.temperature               # (B, HW, N)
        weights = torch.softmax(logits, dim=1)
        return weights.transpose(1, 2) @ self.grid                          # (B, N, 2)
