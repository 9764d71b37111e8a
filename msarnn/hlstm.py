"""Hierarchical LSTM: three low-level LSTMs (left points, right points, motor) under one high-level LSTM.

    hl = HierarchicalLSTM(num_points=6, motor_dim=13, point_hidden=64, motor_hidden=64)
    state = hl.initial_state(batch_size=B)
    pred_left, pred_right, pred_motor, state = hl.step(p_left, p_right, motor, state)
    # p_left, p_right: (B, N, 2) points P_t;  motor: (B, D) normalized R_t
    # pred_left, pred_right: (B, N, 2) P̂_{t+1};  pred_motor: (B, D) normalized R̂_{t+1}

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
