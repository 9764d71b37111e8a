"""Open an `msarnn export-dataset` folder with LeRobot's own LeRobotDataset and compare with our reader.

    python scripts/lerobot_check.py EXPORTED_FOLDER      # with a Python that has lerobot (docs/datasets.md)

Every frame's observation.state and action must equal ours bit for bit; it prints the largest
difference between LeRobot's decoded images and dataio.lerobot_format's decode of the same videos.

The PyPI torchvision wheel is a CUDA build whose compiled ops cannot load beside the CPU torch 2.13
this venv borrows; torchvision then fails at import on registering fake kernels for two ops. Declaring
those two op schemas first lets it import; nothing of torchvision's compiled code is used here
(video decoding goes through torchcodec)."""
import sys
from pathlib import Path

import numpy as np
import torch
torch.library.define("torchvision::nms", "(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
torch.library.define("torchvision::qnms", "(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
root = sys.argv[1]
import lerobot
from importlib.metadata import version
from lerobot.datasets.lerobot_dataset import LeRobotDataset
print("lerobot", version("lerobot"), "torch", torch.__version__, "torchcodec", version("torchcodec"))
ds = LeRobotDataset("local/msarnn-export", root=root, video_backend="torchcodec")
print("episodes", ds.num_episodes, "frames", ds.num_frames, "fps", ds.fps)
print("features", sorted(ds.features))
item = ds[5]
for k, v in item.items():
    print("  ", k, tuple(v.shape) if hasattr(v, "shape") else v)
print("tasks:", ds.meta.tasks.to_dict())
print("stats observation.images.left mean:", ds.meta.stats["observation.images.left"]["mean"].ravel())
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this project, for dataio.lerobot_format
from dataio.lerobot_format import read_lerobot
eps = [ep for _, ep in read_lerobot(root)]
worst = 0
for i in range(len(ds)):
    it = ds[i]
    e, t = int(it["episode_index"]), int(it["frame_index"])
    assert np.array_equal(it["observation.state"].numpy(), eps[e].motor[t]), i
    assert np.array_equal(it["action"].numpy(), eps[e].target[t]), i
    for eye in ("left", "right"):
        img = (it[f"observation.images.{eye}"].numpy().transpose(1, 2, 0) * 255).round().astype(int)
        worst = max(worst, int(np.abs(img - getattr(eps[e], eye)[t].astype(int)).max()))
print(f"all {len(ds)} frames: state and action equal to ours; images max |LeRobot decode - ours| = {worst}")
