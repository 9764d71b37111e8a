"""Deploy without torch: the online policy's step as an ONNX graph, and a policy that runs it.

    msarnn export --policy checkpoints/take_kettle/msa --onnx take_kettle.onnx     # needs torch + onnx
    policy = OnnxPolicy("take_kettle.onnx")          # numpy + opencv + onnxruntime only (no torch)
    policy.reset(); action = policy.step(obs)         # the same contract as msarnn.policy.MSARNNPolicy

The graph is one control step of `MSARNNPolicy` in float32 (bf16 autocast is a CPU-torch runtime
switch, not part of the model):

    inputs   left, right (1, 3, H, W) float32 in [0, 1], the model's input size (mono: right = left)
             motor (1, D) normalized R_t; h_left, c_left, h_right, c_right (1, point_hidden),
             h_motor, c_motor (1, motor_hidden), h_high (1, 2·point_hidden + motor_hidden)
    outputs  pred_motor (1, D) normalized R̂_{t+1}; points_left, points_right (1, N, 2);
             the seven next-state tensors in the same order as the state inputs

Everything the policy needs around the graph (image size, variant, the motor normalization and its
base frame, N) is stored in the ONNX file's metadata (`msarnn` key, JSON), so the .onnx file is
self-describing like a checkpoint folder. `OnnxPolicy` uses the same torch-free `msarnn.preprocess` as training (resize, odometry).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from msarnn.preprocess import resize_images
from robot_hal.odometry import BaseCodec

STATE_NAMES = ("h_left", "c_left", "h_right", "c_right", "h_motor", "c_motor", "h_high")
META_KEY = "msarnn"


def export_onnx(checkpoint: str | Path, out: str | Path, opset: int = 17) -> dict:
    """Write the step graph of `checkpoint` to `out` (atomically); returns the metadata written."""
    import torch
    import onnx

    from msarnn.hlstm import HLSTMState
    from msarnn.policy import MSARNNPolicy

    policy = MSARNNPolicy.from_checkpoint(checkpoint, threads=None, bf16=False, warmup=False)
    model, cfg = policy.model, policy.config
    encoder = model._eval_encoder if model._eval_encoder is not None else model.encoder
    mono = cfg.variant == "mono"

    class Step(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder, self.hlstm = encoder, model.hlstm

        def forward(self, left, right, motor, *state):
            if mono:
                p_left = p_right = self.encoder(left)
            else:
                pts = self.encoder(torch.cat([left, right], 0))
                p_left, p_right = pts[:1], pts[1:]
            _, _, pred_motor, new = self.hlstm.step(p_left, p_right, motor, HLSTMState(*state))
            return (pred_motor, p_left, p_right, *new)

    h, w = cfg.image_height, cfg.image_width
    state = model.initial_state(1, "cpu")
    args = (torch.zeros(1, 3, h, w), torch.zeros(1, 3, h, w), torch.zeros(1, cfg.motor_dim), *state)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on shape checks that are constant for this graph
        torch.onnx.export(Step().eval(), args, str(tmp), dynamo=False, opset_version=opset,
                          input_names=["left", "right", "motor", *STATE_NAMES],
                          output_names=["pred_motor", "points_left", "points_right", *(f"next_{n}" for n in STATE_NAMES)])
    meta = {"format": 1, "checkpoint": str(policy.checkpoint_path), "task": policy.task, "variant": cfg.variant,
            "image_size": [h, w], "num_points": cfg.num_points, "motor_dim": cfg.motor_dim,
            "control_rate_hz": policy.control_rate_hz,
            "state_sizes": [int(s.shape[1]) for s in state], "normalization": policy.normalizer.to_dict()}
    proto = onnx.load(str(tmp))
    entry = proto.metadata_props.add()
    entry.key, entry.value = META_KEY, json.dumps(meta)
    onnx.save(proto, str(tmp))
    tmp.replace(out)
    return meta


class OnnxPolicy:
    """`MSARNNPolicy`'s contract (reset / step(obs) → PolicyAction) on onnxruntime; no torch needed."""

    def __init__(self, path: str | Path, threads: int = 1):
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = int(threads)
        so.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        props = self.session.get_modelmeta().custom_metadata_map
        if META_KEY not in props:
            raise ValueError(f"{path}: not an msarnn export (no {META_KEY!r} metadata); make one with `msarnn export`")
        self.meta = json.loads(props[META_KEY])
        norm = self.meta["normalization"]
        self.mean = np.asarray(norm["mean"], dtype=np.float64)
        self.std = np.asarray(norm["std"], dtype=np.float64)
        self.base_frame = norm.get("base_frame", "world")
        self._codec = BaseCodec(self.base_frame, norm.get("base_repr", "pose"))
        self.task = self.meta.get("task")
        self.control_rate_hz = self.meta.get("control_rate_hz")  # None in exports made before it was recorded
        self._inputs = {i.name for i in self.session.get_inputs()}   # mono's graph has no use for `right`
        self.reset()

    def reset(self) -> None:
        self._state = [np.zeros((1, n), np.float32) for n in self.meta["state_sizes"]]
        self._codec.reset()
        self._t = 0

    def _image(self, img: np.ndarray) -> np.ndarray:
        h, w = self.meta["image_size"]
        return (resize_images(img, h, w).astype(np.float32) / 255.0).transpose(2, 0, 1)[None].copy()

    def step(self, obs):
        from robot_hal.loop import PolicyAction

        t0 = time.perf_counter()
        left = self._image(obs.left)
        right = left if self.meta["variant"] == "mono" else self._image(obs.right)
        motor = np.asarray(obs.motor, dtype=np.float64)
        motor = self._codec.encode(motor)
        m = ((motor - self.mean) / self.std).astype(np.float32)[None]
        feeds = {"left": left, "right": right, "motor": m, **dict(zip(STATE_NAMES, self._state))}
        out = self.session.run(None, {k: v for k, v in feeds.items() if k in self._inputs})
        self._state = out[3:]
        target = out[0][0].astype(np.float64) * self.std + self.mean
        target = self._codec.decode(target)
        info = {"points_left": out[1][0].astype(np.float64), "points_right": out[2][0].astype(np.float64),
                "step": self._t, "latency_s": time.perf_counter() - t0}
        self._t += 1
        return PolicyAction(target=target, info=info)
