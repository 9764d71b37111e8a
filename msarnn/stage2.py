"""Stage 2 of the staged recipe: the hierarchical LSTM alone, on cached attention points, on whole episodes.

    cache = cache_points(model, data, train_idx + val_idx, cfg)     # the frozen encoder, once
    sampler = PointSampler(cache, train_idx, normalizer, data, cfg)
    optimizer = stage2_optimizer(model, cfg)
    metrics = stage2_step(model, optimizer, sampler.batch(k), k, cfg)   # k = 0 .. stage2.steps - 1
    val = evaluate_cached(model, cache, val_idx, normalizer, data, cfg)

Why (../shared/notes/pilot-staged-training-2026-12-21.md, docs/model.md "Staged training"): stage 1
trains the whole model on 50-step windows whose recurrent state starts from zero mid-episode, a few
sequences per update; the encoder learns where to look, but the recurrent core never sees an episode
from its start and gets few updates. Stage 2 freezes the encoder, so its points can be computed once;
an update then costs only the recurrent core's forward and backward over whole episodes.

The cache (`PointCache`): for every episode e and copy k, points (T_e, 2, N, 2) — eye 0 left, 1 right —
from the encoder exactly as the online policy of the stage-2 checkpoint runs it (eval mode, BatchNorm
folded, msarnn.model.fold_for_inference; float32 unless stage2.points_bf16, and the policy follows
that flag: msarnn.online.train_bf16), on the training-time resize of the frames. Copy 0
is the clean frames; copies 1..`stage2.copies` of training episodes are the frames under the recipe's
per-sequence augmentation (msarnn.data), drawn from np.random.default_rng((seed, 17, e, k)), so the
recurrent core sees the points move as they do when the light changes. Validation uses copy 0.

Batches (`PointSampler.batch(k)`): B = stage2.batch_size whole training episodes (a fresh permutation
every epoch, as msarnn.data), each with a random one of its copies, padded and masked; motor inputs
with the recipe's input noise (data.motor_noise per step, data.motor_offset_noise per sequence), point
inputs with stage2.point_noise per step and coordinate (0 in the recipe), targets clean; with
stage2.free_run = p, a share p of the sequences (drawn per sequence) read their own previous motor
prediction as the motor input after step 0 (`free_running`; 0 in the recipe). A pure function of (seed, k): a resumed stage 2 repeats the uninterrupted one.

Loss: the project's L = L_j + α·L_p (msarnn.loss) with α = stage2.alpha; the point targets are the
cached points at t+1 (fixed: the encoder does not move). The chunk head, when the model has one,
keeps its term. With stage2.object_weight w_o > 0 (twin-only), + w_o·L_o: the object probe's term
(msarnn.object_probe; the probe is trained beside the HLSTM and is not part of the model). Learning rate: linear warm-up over stage2.warmup_steps, cosine to lr_min_ratio.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import torch

from msarnn.config import TrainConfig
from msarnn.approach import approach_frames, extended_approach, extended_targets, forward_travel
from msarnn.augment import augment
from msarnn.data import EpisodeData, MotorNormalizer, mask_untaught, pad_rows
from msarnn.hlstm import SequencePredictions
from msarnn.loss import msarnn_loss
from msarnn.model import MSARNN, SequenceOutput
from msarnn.object_probe import ObjectProbe, ObjectTargets, probe_loss
from msarnn.schedules import warmup_cosine


@dataclass
class PointCache:
    """points[e][k]: (T_e, 2, N, 2) float32 tensor, the frozen encoder's points of episode e's copy k;
    motors[e][k]: that copy's (T, D) motor vectors (model view, not normalized) when they are not the
    episode's own (a synthesised longer approach, `extended_approach`), else None; targets[e][k] likewise its
    loss targets when they are the commands ([data] target = "command": `extended_targets`), else None."""

    points: dict[int, list[torch.Tensor]]
    motors: dict[int, list[np.ndarray | None]] | None = None
    targets: dict[int, list[np.ndarray | None]] | None = None

    def copies(self, e: int) -> int:
        return len(self.points[e])

    def motor(self, e: int, k: int) -> np.ndarray | None:
        return None if self.motors is None else self.motors[e][k]

    def target(self, e: int, k: int) -> np.ndarray | None:
        return None if self.targets is None else self.targets[e][k]


@torch.no_grad()
def cache_points(model: MSARNN, data: EpisodeData, train_idx: Sequence[int], val_idx: Sequence[int],
                 cfg: TrainConfig, chunk: int = 150) -> PointCache:
    """The points of every frame of `train_idx` (clean + stage2.copies augmented copies) and `val_idx` (clean).
    Leaves the model in eval mode with a folded encoder (the weights untouched)."""
    model.fold_for_inference()
    model.set_bf16(cfg.stage2.points_bf16)
    device = next(model.parameters()).device
    out: dict[int, list[torch.Tensor]] = {}
    motors: dict[int, list[np.ndarray | None]] = {}
    targets: dict[int, list[np.ndarray | None]] = {}
    train = set(train_idx)
    # the copies are colour-jittered only: a zoomed copy would teach the recurrent core that the object's
    # apparent size says nothing about how far it is (stage 1's zoom_out is for the encoder alone)
    no_zoom = replace(cfg.data, zoom_out=0.0)
    for e in sorted(set(train_idx) | set(val_idx)):
        frames = data.images[e]
        copies = []
        for k in range(1 + (cfg.stage2.copies if e in train else 0)):
            f = frames.float().div_(255.0)
            if k > 0:
                kp = None if data.keypoints is None else data.keypoints[e]  # a backdrop covers none of them
                f, _ = augment(f, np.random.default_rng([cfg.run.seed, 17, e, k]), no_zoom, kp)
            pts = []
            for s in range(0, f.shape[0], chunk):
                part = f[s:s + chunk].to(device)
                pl, pr = model.extract_points(part[:, 0], part[:, 1])
                pts.append(torch.stack([pl, pr], dim=1).float().cpu())
            copies.append(torch.cat(pts, 0))
        out[e] = copies
        motors[e] = [None] * len(copies)
        targets[e] = [None] * len(copies)
        s2 = cfg.stage2
        if e in train and s2.approach_copies > 0 and data.first_target(e) == 0:
            for j in range(s2.approach_copies):
                extra = float(np.random.default_rng([cfg.run.seed, 29, e, j]).uniform(0.0, s2.approach_extend))
                ext = extended_approach(data.motor[e], cfg.data.base_repr, extra)
                if ext is None:
                    continue
                motor, n = ext
                depth = s2.approach_depth + (forward_travel(data.motor[e], cfg.data.base_repr)
                                             if s2.approach_depth_at_goal else 0.0)
                prefix = approach_frames(frames[0].float().div_(255.0), n, extra, depth,
                                         cfg.data.zoom_focus, data.self_mask).to(device)
                pl, pr = model.extract_points(prefix[:, 0], prefix[:, 1])
                out[e].append(torch.cat([torch.stack([pl, pr], dim=1).float().cpu(), copies[0]], 0))
                motors[e].append(motor)
                targets[e].append(None if data.targets is None
                                  else extended_targets(data.targets[e], motor, n, cfg.data.base_repr, extra))
    return PointCache(out, motors, targets)


@dataclass
class PointBatch:
    points: torch.Tensor    # (B, T, 2, N, 2) cached points P_t (eye 0 left, 1 right)
    motor: torch.Tensor     # (B, T, D) normalized, clean: the targets
    motor_in: torch.Tensor  # (B, T, D) the model's motor input (noise added in training)
    mask: torch.Tensor      # (B, T) bool
    object_target: torch.Tensor | None = None  # (B, T, F) the object probe's targets (msarnn.object_probe), or None
    object_mask: torch.Tensor | None = None    # (B, T, F) bool
    points_in: torch.Tensor | None = None      # (B, T, 2, N, 2) the HLSTM's point input when it is not `points`
                                               # (stage2.point_noise added in training); L_p's targets stay `points`
    free: torch.Tensor | None = None           # (B,) bool: sequences whose motor input after step 0 is the model's
                                               # own previous prediction (stage2.free_run), or None
    states: torch.Tensor | None = None         # (B, T, D) the clean observed states when the targets are commands
                                               # ([data] target = "command"); None: `motor` is the states

    def to(self, device) -> "PointBatch":
        opt = lambda x: None if x is None else x.to(device)  # noqa: E731
        return PointBatch(self.points.to(device), self.motor.to(device), self.motor_in.to(device), self.mask.to(device),
                          opt(self.object_target), opt(self.object_mask), opt(self.points_in), opt(self.free),
                          opt(self.states))


def _collate(points: list[torch.Tensor], motors: list[np.ndarray], firsts: list[int],
             objects: list[tuple[np.ndarray, np.ndarray]] | None = None,
             inputs: list[np.ndarray] | None = None) -> PointBatch:
    """motors: the loss targets (normalized); inputs: the motor inputs when they are not the targets
    ([data] target = "command": the states), padded alike."""
    t_max = max(p.shape[0] for p in points)
    ps, ms, masks = [], [], []
    for p, m in zip(points, motors):
        m = torch.as_tensor(m, dtype=torch.float32)
        t = p.shape[0]
        if t < t_max:  # repeat the last step; masked out of the loss
            p = torch.cat([p, p[-1:].expand(t_max - t, *p.shape[1:])], 0)
            m = torch.cat([m, m[-1:].expand(t_max - t, m.shape[1])], 0)
        ps.append(p)
        ms.append(m)
        masks.append(torch.arange(t_max) < t)
    motor = torch.stack(ms)
    states = None if inputs is None else pad_rows(inputs, t_max)
    batch = PointBatch(torch.stack(ps), motor, motor if states is None else states, torch.stack(masks), states=states)
    batch = mask_untaught(batch, firsts)
    if objects is not None:
        ys, vs = [], []
        for (y, v), p in zip(objects, points):
            lead = p.shape[0] - y.shape[0]          # a synthesised approach's prefix: no target
            y = np.concatenate([np.zeros((lead, y.shape[1]), np.float32), y]) if lead > 0 else y[:p.shape[0]]
            v = np.concatenate([np.zeros((lead, v.shape[1]), bool), v]) if lead > 0 else v[:p.shape[0]]
            pad = t_max - y.shape[0]
            ys.append(np.pad(y, ((0, pad), (0, 0))))
            vs.append(np.pad(v, ((0, pad), (0, 0))))
        batch.object_target = torch.from_numpy(np.stack(ys))
        batch.object_mask = torch.from_numpy(np.stack(vs)) & batch.mask[..., None]
    return batch


class PointSampler:
    """Deterministic batches of whole episodes' cached points: `batch(k)` depends only on (seed, k) and the data."""

    def __init__(self, cache: PointCache, indices: Sequence[int], normalizer: MotorNormalizer, data: EpisodeData,
                 cfg: TrainConfig) -> None:
        if not indices:
            raise ValueError("stage 2 needs at least one training episode")
        self.cache, self.indices, self.data, self.cfg = cache, list(indices), data, cfg
        self.motor = {i: normalizer.normalize(data.motor[i]) for i in self.indices}
        self.target = (None if data.targets is None
                       else {i: normalizer.normalize(data.target(i)) for i in self.indices})
        self.normalizer = normalizer
        self._perm: dict[int, np.ndarray] = {}
        self.objects = object_targets(data, self.indices, cfg)

    def _episode(self, j: int) -> int:
        n = len(self.indices)
        epoch, pos = divmod(j, n)
        if epoch not in self._perm:
            self._perm = {epoch: np.random.default_rng([self.cfg.run.seed, 19, epoch]).permutation(n)}
        return self.indices[int(self._perm[epoch][pos])]

    def batch(self, k: int) -> PointBatch:
        cfg = self.cfg
        rng = np.random.default_rng([cfg.run.seed, 23, k])
        bs = cfg.stage2.batch_size
        eps = [self._episode(k * bs + i) for i in range(bs)]
        ks = [int(rng.integers(0, self.cache.copies(e))) for e in eps]
        points = [self.cache.points[e][k] for e, k in zip(eps, ks)]
        motors = [self.motor[e] if self.cache.motor(e, k) is None else self.normalizer.normalize(self.cache.motor(e, k))
                  for e, k in zip(eps, ks)]
        objects = None if self.objects is None else [self.objects[1][e] for e in eps]
        targets = motors if self.target is None else [
            self.target[e] if self.cache.target(e, k) is None else self.normalizer.normalize(self.cache.target(e, k))
            for e, k in zip(eps, ks)]
        batch = _collate(points, targets, [self.data.first_target(e) for e in eps], objects,
                         inputs=None if self.target is None else motors)
        d = cfg.data
        if d.motor_noise > 0 or d.motor_offset_noise > 0:
            b, t, dim = batch.motor.shape
            noise = rng.standard_normal(size=(b, t, dim)) * d.motor_noise
            noise = noise + rng.standard_normal(size=(b, 1, dim)) * d.motor_offset_noise
            batch.motor_in = batch.motor_in + torch.from_numpy(noise.astype(np.float32))
        if cfg.stage2.point_noise > 0:
            noise = rng.standard_normal(size=tuple(batch.points.shape)) * cfg.stage2.point_noise
            batch.points_in = batch.points + torch.from_numpy(noise.astype(np.float32))
        if cfg.stage2.free_run > 0:
            batch.free = torch.from_numpy(rng.random(batch.motor.shape[0]) < cfg.stage2.free_run)
        return batch

    def epochs(self, steps: int) -> float:
        return steps * self.cfg.stage2.batch_size / len(self.indices)


def object_targets(data: EpisodeData, train_idx: Sequence[int], cfg: TrainConfig
                   ) -> tuple[ObjectTargets, dict[int, tuple[np.ndarray, np.ndarray]]] | None:
    """With stage2.object_weight > 0: the probe's statistics (fitted on `train_idx`) and every episode's
    (targets (T, F), mask (T, F)); else None."""
    if cfg.stage2.object_weight <= 0:
        return None
    targets = ObjectTargets.fit(data.keypoints, train_idx)
    return targets, {e: targets.episode(data.keypoints[e]) for e in range(len(data))}


def make_probe(model: MSARNN, data: EpisodeData, cfg: TrainConfig) -> ObjectProbe | None:
    """The object probe stage 2 trains beside the HLSTM (stage2.object_weight > 0), initialised from the run's
    seed alone (not from the global RNG's state); None when off."""
    if cfg.stage2.object_weight <= 0:
        return None
    if data.keypoints is None:
        raise ValueError("[stage2] object_weight > 0 needs keypoints_px in the episodes (twin datasets since 2026-12-15)")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.run.seed + 31)
        return ObjectProbe(model.config.motor_hidden, 3 * data.keypoints[0].shape[2])


def _forward(model: MSARNN, batch: PointBatch) -> tuple[SequenceOutput, torch.Tensor]:
    p_left, p_right = batch.points[:, :, 0], batch.points[:, :, 1]
    fed = batch.points if batch.points_in is None else batch.points_in
    if batch.free is not None and bool(batch.free.any()):
        clean = batch.motor if batch.states is None else batch.states  # the input noise is what was added to these
        seq = free_running(model.hlstm, fed[:, :, 0], fed[:, :, 1], batch.motor_in, batch.free, batch.motor_in - clean)
    else:
        seq = model.hlstm.sequence(fed[:, :, 0], fed[:, :, 1], batch.motor_in)
    chunk = None
    if model.config.chunk_horizon > 0:
        b, t = batch.motor.shape[:2]
        chunk = model.chunk_head(seq.h_motor).reshape(b, t, model.config.chunk_horizon, model.config.motor_dim)
    return SequenceOutput(p_left, p_right, seq.pred_left, seq.pred_right, seq.pred_motor, chunk), seq.h_motor


def free_running(hlstm, p_left: torch.Tensor, p_right: torch.Tensor, motor_in: torch.Tensor, free: torch.Tensor,
                 noise: torch.Tensor | None = None) -> SequencePredictions:
    """`HierarchicalLSTM.sequence` where the sequences `free` (B,) bool read, from step 1 on, their own previous
    motor prediction (detached, plus `noise` (B, T, D) at that step when given) instead of `motor_in` (B, T, D):
    as the online policy, whose next observed state is where its last target took the robot. In stage 2 the
    targets stay the demonstration's next states, so an error made early is to be corrected, not carried: a
    recurrent core that reads the demonstration's motor history for where to go (a lateral drive, the
    object's depth) finds none there and must read the points (p_left, p_right (B, T, N, 2)). Other
    sequences are teacher-forced on `motor_in`. A step loop (HierarchicalLSTM.step). Validation,
    `evaluate_cached`, stays teacher-forced: its losses compare across runs with and without this.
    With [data] target = "command" the prediction fed back is the command, standing in for the state it
    leads to, as online, where the robot's next state is where that command took it."""
    b, t = motor_in.shape[:2]
    state = hlstm.initial_state(b, motor_in.device)
    free = free.to(motor_in.device)[:, None]
    outs_l, outs_r, outs_j, hs = [], [], [], []
    prev = None
    for i in range(t):
        m_in = motor_in[:, i]
        if prev is not None:
            m_in = torch.where(free, prev.detach() + (0.0 if noise is None else noise[:, i]), m_in)
        pl, pr, pj, state = hlstm.step(p_left[:, i], p_right[:, i], m_in, state)
        outs_l.append(pl)
        outs_r.append(pr)
        outs_j.append(pj)
        hs.append(state.h_motor)
        prev = pj
    return SequencePredictions(torch.stack(outs_l, 1), torch.stack(outs_r, 1), torch.stack(outs_j, 1),
                               torch.stack(hs, 1), state)


def forward_cached(model: MSARNN, batch: PointBatch) -> SequenceOutput:
    """The model's SequenceOutput over a batch of cached points (the fast HLSTM sequence forward)."""
    return _forward(model, batch)[0]


def stage2_parameters(model: MSARNN) -> list[torch.nn.Parameter]:
    """What stage 2 trains: the hierarchical LSTM and, when present, the chunk head (never the encoder)."""
    params = list(model.hlstm.parameters())
    if model.config.chunk_horizon > 0:
        params += list(model.chunk_head.parameters())
    return params


def stage2_optimizer(model: MSARNN, cfg: TrainConfig, probe: ObjectProbe | None = None) -> torch.optim.Optimizer:
    """Adam over stage2_parameters; with [stage2] point_input_lr ≠ 1 the point LSTMs' input weights are a
    second parameter group whose learning rate is that multiple of the schedule's (stage2_step); the object
    probe, when given, is a last group at the schedule's rate."""
    s = cfg.stage2
    point_in = [] if s.point_input_lr == 1.0 else [model.hlstm.lstm_left.weight_ih, model.hlstm.lstm_right.weight_ih]
    rest = [p for p in stage2_parameters(model) if all(p is not q for q in point_in)]
    groups = [{"params": rest, "lr_scale": 1.0}]
    if point_in:
        groups.append({"params": point_in, "lr_scale": s.point_input_lr})
    if probe is not None:
        groups.append({"params": list(probe.parameters()), "lr_scale": 1.0})
    return torch.optim.Adam(rest if len(groups) == 1 else groups, lr=s.lr, weight_decay=s.weight_decay)


def lr2_at(k: int, cfg: TrainConfig) -> float:
    """Stage 2's learning rate at its update k (0-based)."""
    s = cfg.stage2
    return warmup_cosine(k, s.steps, s.lr, s.warmup_steps, s.lr_min_ratio)


def stage2_step(model: MSARNN, optimizer: torch.optim.Optimizer, batch: PointBatch, k: int, cfg: TrainConfig,
                probe: ObjectProbe | None = None) -> dict:
    """One stage-2 update k (0-based) over one PointBatch; returns its metrics (FloatingPointError if not finite)."""
    lr = lr2_at(k, cfg)
    for group in optimizer.param_groups:
        group["lr"] = lr * group.get("lr_scale", 1.0)
    out, h_motor = _forward(model, batch)
    terms = msarnn_loss(out, batch.motor, batch.mask, cfg.stage2.alpha, cfg.optim.smooth_weight,
                        chunk_weight=cfg.optim.chunk_weight)
    total = terms.total
    l_obj = None
    if probe is not None:
        l_obj = probe_loss(probe(h_motor), batch.object_target, batch.object_mask)
        total = total + cfg.stage2.object_weight * l_obj
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    if cfg.stage2.grad_clip > 0:
        params = stage2_parameters(model) + ([] if probe is None else list(probe.parameters()))
        torch.nn.utils.clip_grad_norm_(params, cfg.stage2.grad_clip)
    optimizer.step()
    loss = float(total.detach())
    if not math.isfinite(loss):
        raise FloatingPointError(f"stage 2 update {k + 1}: loss is {loss}; lower stage2.lr or set stage2.grad_clip")
    metrics = {"loss": loss, "joint": terms.joint.item(), "motor": terms.motor.item(), "smooth": terms.smooth.item(),
               "points": terms.points.item(), "alpha": cfg.stage2.alpha, "lr": lr}
    if terms.chunk is not None:
        metrics["chunk"] = terms.chunk.item()
    if l_obj is not None:
        metrics["object"] = l_obj.item()
    return metrics


@torch.no_grad()
def evaluate_cached(model: MSARNN, cache: PointCache, indices: Sequence[int], normalizer: MotorNormalizer,
                    data: EpisodeData, cfg: TrainConfig, probe: ObjectProbe | None = None,
                    objects: dict[int, tuple[np.ndarray, np.ndarray]] | None = None) -> dict:
    """Mean loss terms over the clean copies of whole episodes `indices` (weighted by their valid steps); with a
    probe and the episodes' targets (object_targets(...)[1]), "object" too: L_o alone (the total excludes it, so
    the validation loss compares across object weights)."""
    sums: dict[str, float] = {}
    weight = 0.0
    obj_sum, obj_n = 0.0, 0.0
    bs = cfg.stage2.batch_size
    for s in range(0, len(indices), bs):
        eps = list(indices[s:s + bs])
        batch = _collate([cache.points[e][0] for e in eps], [normalizer.normalize(data.target(e)) for e in eps],
                         [data.first_target(e) for e in eps], None if objects is None else [objects[e] for e in eps],
                         inputs=None if data.targets is None else [normalizer.normalize(data.motor[e]) for e in eps])
        out, h_motor = _forward(model, batch)
        terms = msarnn_loss(out, batch.motor, batch.mask, cfg.stage2.alpha, cfg.optim.smooth_weight,
                            chunk_weight=cfg.optim.chunk_weight)
        w = float(batch.mask[:, 1:].sum())
        for key in ("total", "joint", "motor", "smooth", "points", "chunk"):
            if getattr(terms, key) is not None:
                sums[key] = sums.get(key, 0.0) + w * float(getattr(terms, key))
        weight += w
        if probe is not None and objects is not None:
            n = float(batch.object_mask[:, :-1].sum())
            obj_sum += n * float(probe_loss(probe(h_motor), batch.object_target, batch.object_mask))
            obj_n += n
    out = {("loss" if k == "total" else k): v / max(weight, 1.0) for k, v in sums.items()}
    if probe is not None and objects is not None:
        out["object"] = obj_sum / max(obj_n, 1.0)
    return out
