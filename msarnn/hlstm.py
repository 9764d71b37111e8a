"""Hierarchical LSTM: three low-level LSTMs (left points, right points, motor) under one high-level LSTM.

    hl = HierarchicalLSTM(num_points=6, motor_dim=13, point_hidden=64, motor_hidden=64)
    state = hl.initial_state(batch_size=B)
    pred_left, pred_right, pred_motor, state = hl.step(p_left, p_right, motor, state)
    # p_left, p_right: (B, N, 2) points P_t;  motor: (B, D) normalized R_t
    # pred_left, pred_right: (B, N, 2) P̂_{t+1};  pred_motor: (B, D) normalized R̂_{t+1}
    seq = hl.sequence(p_left_seq, p_right_seq, motor_seq)     # the same over (B, T, ...) at once, faster
    seq.pred_left, seq.pred_right (B, T, N, 2); seq.pred_motor (B, T, D); seq.h_motor (B, T, motor_hidden)

One step t (paper §III-B, eq. 5):
    (h^k, c̃^k) = LSTM_k(x^k_t, (h^k_t, c^k_t))              k ∈ {l, r, j}: x^l = P^left_t, x^r = P^right_t, x^j = R_t
    c̃          = [c̃^l, c̃^r, c̃^j]                          (B, C), C = 2·point_hidden + motor_hidden
    (h^H_{t+1}, [c^l, c^r, c^j]_{t+1}) = LSTM_H(c̃, (h^H_t, c̃))
    P̂^left_{t+1} = W_l h^l,  P̂^right_{t+1} = W_r h^r,  R̂_{t+1} = W_j h^j    (linear heads)
    h^k_{t+1} = h^k

Choices where the paper is ambiguous (also in docs/model.md):
  * LSTM_H reads the concatenated low-level cells as its input and also carries them as its own
    cell state, so its output cell state *is* the next low-level cells (split in l, r, j order);
    it keeps its own hidden state h^H. This is the literal reading of eq. 5 and of "the cell
    states ... are concatenated and input into a high-level LSTM".
  * Each low-level LSTM predicts its own next values from its hidden state with a linear head
    (no output activation: points are trained towards [0, 1] targets, motors are z-scored).
  * Consequence of eq. 5: information crosses modalities through the cells, so the motor
    prediction at t sees the images of t-1 and earlier (one control period, 0.1 s, of delay).
"""
from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn


class HLSTMState(NamedTuple):
    """Recurrent state, each (B, size): low-level (h, c) for left, right, motor; high-level h."""

    h_left: torch.Tensor
    c_left: torch.Tensor
    h_right: torch.Tensor
    c_right: torch.Tensor
    h_motor: torch.Tensor
    c_motor: torch.Tensor
    h_high: torch.Tensor


class SequencePredictions(NamedTuple):
    """`HierarchicalLSTM.sequence` over T steps: predictions (B, T, ...) and the final state."""

    pred_left: torch.Tensor    # (B, T, N, 2) P̂_{t+1}
    pred_right: torch.Tensor   # (B, T, N, 2)
    pred_motor: torch.Tensor   # (B, T, D)    R̂_{t+1}
    h_motor: torch.Tensor      # (B, T, motor_hidden) the motor LSTM's hidden state after each step
    state: HLSTMState


class HierarchicalLSTM(nn.Module):
    def __init__(self, num_points: int = 6, motor_dim: int = 13, point_hidden: int = 64, motor_hidden: int = 64):
        super().__init__()
        self.num_points = num_points
        self.motor_dim = motor_dim
        self.point_hidden = point_hidden
        self.motor_hidden = motor_hidden
        self.cell_size = 2 * point_hidden + motor_hidden
        self.lstm_left = nn.LSTMCell(2 * num_points, point_hidden)
        self.lstm_right = nn.LSTMCell(2 * num_points, point_hidden)
        self.lstm_motor = nn.LSTMCell(motor_dim, motor_hidden)
        self.lstm_high = nn.LSTMCell(self.cell_size, self.cell_size)
        self.head_left = nn.Linear(point_hidden, 2 * num_points)
        self.head_right = nn.Linear(point_hidden, 2 * num_points)
        self.head_motor = nn.Linear(motor_hidden, motor_dim)

    def initial_state(self, batch_size: int, device: torch.device | str = "cpu") -> HLSTMState:
        zp = lambda: torch.zeros(batch_size, self.point_hidden, device=device)  # noqa: E731
        zj = lambda: torch.zeros(batch_size, self.motor_hidden, device=device)  # noqa: E731
        return HLSTMState(zp(), zp(), zp(), zp(), zj(), zj(), torch.zeros(batch_size, self.cell_size, device=device))

    def step(self, p_left: torch.Tensor, p_right: torch.Tensor, motor: torch.Tensor, state: HLSTMState):
        b = motor.shape[0]
        h_l, c_l = self.lstm_left(p_left.reshape(b, -1), (state.h_left, state.c_left))
        h_r, c_r = self.lstm_right(p_right.reshape(b, -1), (state.h_right, state.c_right))
        h_j, c_j = self.lstm_motor(motor, (state.h_motor, state.c_motor))
        cells = torch.cat([c_l, c_r, c_j], dim=-1)
        h_high, c_high = self.lstm_high(cells, (state.h_high, cells))
        c_l, c_r, c_j = torch.split(c_high, [self.point_hidden, self.point_hidden, self.motor_hidden], dim=-1)
        pred_left = self.head_left(h_l).reshape(b, self.num_points, 2)
        pred_right = self.head_right(h_r).reshape(b, self.num_points, 2)
        pred_motor = self.head_motor(h_j)
        return pred_left, pred_right, pred_motor, HLSTMState(h_l, c_l, h_r, c_r, h_j, c_j, h_high)

    def sequence(self, p_left: torch.Tensor, p_right: torch.Tensor, motor: torch.Tensor,
                 state: HLSTMState | None = None) -> SequencePredictions:
        """`step` over a whole sequence (full BPTT), the same function computed with fewer, larger ops:
        p_left, p_right (B, T, N, 2), motor (B, T, D).

        What makes it fast (docs/benchmarks.md, "Stage 2"): the low-level LSTMs' input projections
        for all T steps in one matmul each; per step, the three low-level recurrent matmuls as one
        batched matmul (when point_hidden == motor_hidden) and the high-level LSTM as one addmm on
        [cells, h^H]; one sigmoid over all gates; the linear heads once after the loop. Equal to the
        step loop up to float rounding (tests/msarnn/test_hlstm.py: outputs and gradients)."""
        b, t = motor.shape[:2]
        if state is None:
            state = self.initial_state(b, motor.device)
        cells = (self.lstm_left, self.lstm_right, self.lstm_motor)
        inputs = (p_left.reshape(b, t, -1), p_right.reshape(b, t, -1), motor)
        x = [F.linear(xi, c.weight_ih, c.bias_ih + c.bias_hh) for c, xi in zip(cells, inputs)]  # (B, T, 4H_k)
        sizes = (self.point_hidden, self.point_hidden, self.motor_hidden)
        high = self.lstm_high
        w_high = torch.cat([high.weight_ih, high.weight_hh], dim=1).t()   # (2C, 4C)
        b_high = high.bias_ih + high.bias_hh
        h_high = state.h_high
        hs_l: list[torch.Tensor] = []
        hs_r: list[torch.Tensor] = []
        hs_j: list[torch.Tensor] = []
        if len(set(sizes)) == 1:  # one batched matmul for the three low-level LSTMs
            hdim = sizes[0]
            x_all = torch.stack(x, dim=0).unbind(2)                            # T × (3, B, 4H): one backward op
            w_hh = torch.stack([c.weight_hh.t() for c in cells], dim=0)        # (3, H, 4H)
            h = torch.stack([state.h_left, state.h_right, state.h_motor], 0)   # (3, B, H)
            c = torch.stack([state.c_left, state.c_right, state.c_motor], 0)
            cs = self.cell_size
            hs = []
            for i in range(t):  # chunk/split rather than slices: their backward is one cat, not a zero-fill each
                gates = torch.baddbmm(x_all[i], h, w_hh)                      # (3, B, 4H) order i, f, g, o
                g_i, g_f, g_g, g_o = gates.chunk(4, dim=-1)
                c = torch.sigmoid(g_f) * c + torch.sigmoid(g_i) * torch.tanh(g_g)
                h = torch.sigmoid(g_o) * torch.tanh(c)
                cell_in = c.transpose(0, 1).reshape(b, cs)                     # [c̃^l, c̃^r, c̃^j]
                g_high = torch.addmm(b_high, torch.cat([cell_in, h_high], dim=1), w_high)
                q_i, q_f, q_g, q_o = g_high.chunk(4, dim=1)
                c_high = torch.sigmoid(q_f) * cell_in + torch.sigmoid(q_i) * torch.tanh(q_g)
                h_high = torch.sigmoid(q_o) * torch.tanh(c_high)
                c = c_high.reshape(b, 3, hdim).transpose(0, 1)
                hs.append(h)
            seq_all = torch.stack(hs, dim=2)                                   # (3, B, T, H)
            h_l, h_r, h_j = h.unbind(0)
            c_l, c_r, c_j = c.unbind(0)
        else:  # different widths: the three low-level cells one by one, the rest as above
            h_l, c_l, h_r, c_r, h_j, c_j = (state.h_left, state.c_left, state.h_right, state.c_right,
                                            state.h_motor, state.c_motor)
            for i in range(t):
                h_l, c_l = _lstm_cell(x[0][:, i], h_l, c_l, self.lstm_left.weight_hh)
                h_r, c_r = _lstm_cell(x[1][:, i], h_r, c_r, self.lstm_right.weight_hh)
                h_j, c_j = _lstm_cell(x[2][:, i], h_j, c_j, self.lstm_motor.weight_hh)
                cell_in = torch.cat([c_l, c_r, c_j], dim=1)
                g_high = torch.addmm(b_high, torch.cat([cell_in, h_high], dim=1), w_high)
                s_high = torch.sigmoid(g_high)
                cs = self.cell_size
                c_high = s_high[:, cs:2 * cs] * cell_in + s_high[:, :cs] * torch.tanh(g_high[:, 2 * cs:3 * cs])
                h_high = s_high[:, 3 * cs:] * torch.tanh(c_high)
                c_l, c_r, c_j = torch.split(c_high, list(sizes), dim=1)
                hs_l.append(h_l)
                hs_r.append(h_r)
                hs_j.append(h_j)
        n = self.num_points
        if hs_l:
            seq_l, seq_r, seq_j = torch.stack(hs_l, 1), torch.stack(hs_r, 1), torch.stack(hs_j, 1)
        else:
            seq_l, seq_r, seq_j = seq_all.unbind(0)
        return SequencePredictions(self.head_left(seq_l).reshape(b, t, n, 2), self.head_right(seq_r).reshape(b, t, n, 2),
                                   self.head_motor(seq_j), seq_j, HLSTMState(h_l, c_l, h_r, c_r, h_j, c_j, h_high))


def _lstm_cell(x_proj: torch.Tensor, h: torch.Tensor, c: torch.Tensor, w_hh: torch.Tensor):
    """One LSTMCell step whose input projection (with both biases) is already in x_proj (B, 4H)."""
    hdim = h.shape[1]
    gates = torch.addmm(x_proj, h, w_hh.t())
    sig = torch.sigmoid(gates)
    c = sig[:, hdim:2 * hdim] * c + sig[:, :hdim] * torch.tanh(gates[:, 2 * hdim:3 * hdim])
    return sig[:, 3 * hdim:] * torch.tanh(c), c
