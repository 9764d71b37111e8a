"""robot_hal.odometry: the base as a pose in the odometry frame, or as a per-step velocity (BaseCodec)."""
import numpy as np
import pytest

from robot_hal.odometry import (BaseCodec, apply_base_step, base_step, integrate_base_steps, to_start_frame)


def _drive(T=60, seed=0):
    """(T, 13) motor vectors of a base that curves, stops, turns past ±π and reverses (world frame)."""
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(T, 13)) * 0.1
    v = np.r_[np.linspace(0, 0.05, T // 3), np.zeros(T // 6), -0.03 * np.ones(T - T // 3 - T // 6)]
    w = 0.2 * np.sin(np.arange(T) / 5.0)
    pose = np.array([1.5, -0.7, 3.0])
    for t in range(T):
        m[t, 9:12] = pose
        pose = apply_base_step(pose, [v[t], 0.01 * rng.normal(), w[t]])
    return m


def test_a_step_and_its_inverse_round_trip_and_do_not_depend_on_the_frame():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    d = base_step(a, b)
    back = apply_base_step(a, d)
    assert np.allclose(back[:, :2], b[:, :2])
    assert np.allclose(np.angle(np.exp(1j * (back[:, 2] - b[:, 2]))), 0)
    assert np.all(np.abs(d[:, 2]) <= np.pi)
    # the displacement in the start frame is the displacement in the world frame
    origin = np.array([0.4, 2.0, -1.1])
    ma, mb = np.zeros((50, 13)), np.zeros((50, 13))
    ma[:, 9:12], mb[:, 9:12] = a, b
    assert np.allclose(base_step(to_start_frame(ma, origin)[:, 9:12], to_start_frame(mb, origin)[:, 9:12]), d)
    # straight ahead is +x whatever the heading
    assert np.allclose(base_step([1, 1, np.pi / 2], [1, 1.2, np.pi / 2]), [0.2, 0, 0])


def test_integrating_the_velocity_view_reproduces_the_recorded_poses():
    motor = _drive()
    seen = BaseCodec("start", "velocity").encode_sequence(motor)
    assert np.allclose(seen[0, 9:12], 0)                     # nothing moved before the first observation
    assert np.array_equal(np.delete(seen, [9, 10, 11], 1), np.delete(motor, [9, 10, 11], 1))
    poses = integrate_base_steps(motor[0, 9:12], seen[:, 9:12])
    assert np.allclose(poses[:, :2], motor[:, 9:11], atol=1e-9)
    assert np.allclose(np.angle(np.exp(1j * (poses[:, 2] - motor[:, 11]))), 0, atol=1e-9)


def test_online_decode_applies_the_predicted_step_to_the_latest_observed_pose():
    motor = _drive()
    codec = BaseCodec("start", "velocity")
    seen = codec.encode_sequence(motor)
    codec.reset()
    for t in range(len(motor) - 1):
        codec.encode(motor[t])
        target = codec.decode(seen[t + 1])                   # a perfect prediction of the next displacement
        assert np.allclose(target[:9], seen[t + 1, :9]) and target[12] == seen[t + 1, 12]
        assert np.allclose(target[9:11], motor[t + 1, 9:11], atol=1e-9)
    # a zero prediction holds the base where it is now, not where the episode started
    assert np.allclose(codec.decode(np.zeros(13))[9:12], motor[-2, 9:12])


@pytest.mark.parametrize("frame,repr", [("start", "velocity"), ("start", "pose"), ("world", "velocity"), ("world", "pose")])
def test_encoded_targets_decode_online_into_the_targets_themselves(frame, repr):
    """encode_targets: whatever the view, a perfect prediction of row t + 1, decoded right after encoding
    the state observed at t, is that target in the world frame — a commanded pose ahead of the base too."""
    motor = _drive(seed=3)
    rng = np.random.default_rng(4)
    targets = motor + rng.normal(size=motor.shape) * 0.05    # commands that lead the observed states
    targets[0] = motor[0]
    want = BaseCodec(frame, repr).encode_targets(motor, targets)
    assert np.array_equal(np.delete(want, [9, 10, 11], 1), np.delete(targets, [9, 10, 11], 1))
    codec = BaseCodec(frame, repr)
    for t in range(len(motor) - 1):
        codec.encode(motor[t])
        got = codec.decode(want[t + 1])
        assert np.allclose(got[9:11], targets[t + 1, 9:11], atol=1e-9)
        assert np.allclose(np.angle(np.exp(1j * (got[11] - targets[t + 1, 11]))), 0, atol=1e-9)
    if repr == "velocity":                                   # not the step between two commands
        assert np.allclose(want[0, 9:12], 0)
        assert not np.allclose(want[1:, 9:12], BaseCodec(frame, repr).encode_sequence(targets)[1:, 9:12], atol=1e-3)


def test_encoded_targets_refuse_mismatched_shapes():
    with pytest.raises(ValueError, match=r"states \(5, 13\) and targets \(4, 13\) must both be \(T, 13\)"):
        BaseCodec("start", "velocity").encode_targets(np.zeros((5, 13)), np.zeros((4, 13)))


def test_the_pose_codec_is_the_odometry_frame_and_world_pose_the_identity():
    motor = _drive()
    seen = BaseCodec("start", "pose").encode_sequence(motor)
    assert np.allclose(seen, to_start_frame(motor, motor[0, 9:12]))
    codec = BaseCodec("start", "pose")
    codec.encode(motor[0])
    codec.encode(motor[5])
    assert np.allclose(codec.decode(seen[7]), motor[7])
    assert BaseCodec().identity and np.array_equal(BaseCodec().encode_sequence(motor), motor)


def test_bad_codec_settings_and_order_are_refused():
    with pytest.raises(ValueError, match=r"base_repr 'twist' not in \['pose', 'velocity'\]"):
        BaseCodec("start", "twist")
    with pytest.raises(ValueError, match="base_frame 'odom' not in"):
        BaseCodec("odom", "pose")
    with pytest.raises(RuntimeError, match="before any encode"):
        BaseCodec("start", "velocity").decode(np.zeros(13))
