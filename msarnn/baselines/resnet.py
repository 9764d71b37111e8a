"""ResNet-18 image backbone (He et al. 2016) and the spatial-softmax keypoint head of Diffusion Policy.

    net = ResNet18(width=16, norm="batch", stem_stride=1)
    fmap = net(images)          # images (B, 3, H, W) float in [0, 1] → (B, 8·width, H/8, W/8) with stem_stride 1
    head = SpatialSoftmax(in_channels=128, keypoints=32)
    kp = head(fmap)             # (B, keypoints, 2): expected (x, y) in [-1, 1] of each keypoint's softmax map

Architecture: stem, then four stages of two BasicBlocks (3×3 conv-norm-ReLU, 3×3 conv-norm, identity
or 1×1/2 projection shortcut, ReLU) with widths w, 2w, 4w, 8w; stages 2-4 halve the resolution.
The published stem is a 7×7/2 convolution and a 3×3/2 max-pool (stem_stride=2 here); at this
project's 32×64 input that leaves a 1×2 map, so the default stem is one 3×3/1 convolution without
pooling (a 4×8 map). `norm="group"` replaces every BatchNorm by GroupNorm with width/16 groups
(at least 1), as Diffusion Policy does (BatchNorm and EMA of the weights do not mix).

Inputs are scaled with ImageNet's mean and std inside the module (what the published models do
with their pretrained weights; here the weights start random, no download).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    return nn.GroupNorm(max(1, channels // 16), channels)


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int, norm: str):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = _norm(norm, c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = _norm(norm, c_out)
        self.down = None
        if stride != 1 or c_in != c_out:
            self.down = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), _norm(norm, c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + (x if self.down is None else self.down(x)))


class ResNet18(nn.Module):
    """(B, 3, H, W) in [0, 1] → feature map (B, out_channels, H', W'); H' = H/8 (stem_stride 1) or H/32 (2)."""

    def __init__(self, width: int = 16, norm: str = "batch", stem_stride: int = 1):
        super().__init__()
        if norm not in ("batch", "group"):
            raise ValueError(f"norm must be 'batch' or 'group', got {norm!r}")
        if stem_stride == 2:
            stem = [nn.Conv2d(3, width, 7, 2, 3, bias=False), _norm(norm, width), nn.ReLU(), nn.MaxPool2d(3, 2, 1)]
        elif stem_stride == 1:
            stem = [nn.Conv2d(3, width, 3, 1, 1, bias=False), _norm(norm, width), nn.ReLU()]
        else:
            raise ValueError(f"stem_stride must be 1 or 2, got {stem_stride}")
        self.stem = nn.Sequential(*stem)
        widths = [width, 2 * width, 4 * width, 8 * width]
        stages, c_in = [], width
        for i, c in enumerate(widths):
            stride = 1 if i == 0 else 2
            stages.append(nn.Sequential(BasicBlock(c_in, c, stride, norm), BasicBlock(c, c, 1, norm)))
            c_in = c
        self.stages = nn.Sequential(*stages)
        self.out_channels = widths[-1]
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.stages(self.stem((images - self.mean) / self.std))


class SpatialSoftmax(nn.Module):
    """Feature map (B, C, H, W) → keypoints (B, K, 2): a 1×1 conv to K maps, softmax over H·W, expected
    (x, y) on a [-1, 1] grid (Levine et al. 2016; Diffusion Policy's image encoder head)."""

    def __init__(self, in_channels: int, keypoints: int, height: int, width: int):
        super().__init__()
        self.proj = nn.Conv2d(in_channels, keypoints, 1)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, height), torch.linspace(-1, 1, width), indexing="ij")
        self.register_buffer("grid", torch.stack([xs.flatten(), ys.flatten()], -1), persistent=False)  # (H·W, 2)

    def forward(self, fmap: torch.Tensor) -> torch.Tensor:
        logits = self.proj(fmap).flatten(2).float()          # (B, K, H·W)
        return torch.softmax(logits, -1) @ self.grid          # (B, K, 2)
