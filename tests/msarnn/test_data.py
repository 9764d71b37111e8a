import numpy as np
import pytest
import torch
from conftest import offset_commands, write_synthetic_dataset

from msarnn.config import DataConfig
from msarnn.data import (MotorNormalizer, SequenceSampler, full_sequences, load_episodes, resize_images,
                         split_indices, to_model_images)
from dataio.dataset import DatasetError


def test_resize_is_area_averaging_and_identity_at_the_same_size():
    img = np.zeros((8, 16, 3), np.uint8)
    img[:, ::2] = 200  # alternating columns: area averaging gives the mean, not an aliased pick
    small = resize_images(img[None], 4, 8)[0]
    assert small.shape == (4, 8, 3) and np.all(small == 100)
    same = resize_images(img, 8, 16)
    assert np.array_equal(same, img) and same is not img
    assert to_model_images(img).shape == (3, 8, 16) and to_model_images(img).max() <= 1


def test_normalizer_round_trip_and_floor():
    rng = np.random.default_rng(0)
    motors = [rng.normal(size=(20, 13)).astype(np.float32) for _ in range(3)]
    motors[0][:, 12] = 0.3
    for m in motors:
        m[:, 12] = 0.3  # a DoF that never moves
    norm = MotorNormalizer.fit(motors)
    assert norm.std[12] == pytest.approx(1e-3)
    x = motors[1]
    assert np.allclose(norm.denormalize(norm.normalize(x)), x, atol=1e-5)
    z = norm.normalize(np.concatenate(motors))
    assert np.allclose(z[:, :12].mean(0), 0, atol=1e-5) and np.allclose(z[:, :12].std(0), 1, atol=1e-4)
    again = MotorNormalizer.from_dict(norm.to_dict())
    assert np.array_equal(again.mean, norm.mean) and np.array_equal(again.std, norm.std)


def test_split_is_seeded_disjoint_and_keeps_one_validation_episode():
    tr, va = split_indices(10, 0.2, seed=1)
    assert len(va) == 2 and not set(tr) & set(va) and sorted(tr + va) == list(range(10))
    assert split_indices(10, 0.2, seed=1) == (tr, va)
    assert len(split_indices(3, 0.05, 0)[1]) == 1
    assert split_indices(3, 0.0, 0) == ([0, 1, 2], [])


@pytest.fixture
def data(tmp_path):
    write_synthetic_dataset(tmp_path / "d", n=5, lengths=[12, 12, 10, 12, 9])
    return load_episodes(tmp_path / "d", 8, 16)


def test_load_resizes_once_and_keeps_uint8(data):
    assert len(data) == 5 and data.images[0].dtype == torch.uint8
    assert data.images[0].shape == (12, 2, 3, 8, 16) and data.images[4].shape[0] == 9


def test_load_rejects_a_folder_without_episodes(tmp_path):
    with pytest.raises(DatasetError, match="no episode"):
        load_episodes(tmp_path, 8, 16)


def test_batches_depend_only_on_seed_and_step_and_cover_each_epoch(data):
    norm = MotorNormalizer.fit(data.motor)
    idx = [0, 1, 2, 3]
    aug = DataConfig(brightness=0.3, shift_px=2)
    a = SequenceSampler(data, idx, norm, batch_size=2, aug=aug, seed=4)
    b = SequenceSampler(data, idx, norm, batch_size=2, aug=aug, seed=4)
    b.batch(7)  # visiting other steps first changes nothing
    for step in (0, 3, 1):
        x, y = a.batch(step), b.batch(step)
        assert torch.equal(x.left, y.left) and torch.equal(x.motor, y.motor)
    assert not torch.equal(a.batch(0).left, a.batch(1).left)
    # Two steps of batch 2 = one epoch over 4 episodes: every episode exactly once.
    seen = [a._episode(k) for k in range(4)]
    assert sorted(seen) == idx


def test_padding_and_mask_for_shorter_episodes(data):
    norm = MotorNormalizer.fit(data.motor)
    batches = list(full_sequences(data, [0, 4], norm, batch_size=2))
    assert len(batches) == 1
    bt = batches[0]
    assert bt.left.shape == (2, 12, 3, 8, 16)
    assert bt.mask[0].all() and bt.mask[1, :9].all() and not bt.mask[1, 9:].any()


def test_windows_have_the_requested_length(data):
    norm = MotorNormalizer.fit(data.motor)
    s = SequenceSampler(data, [0, 1, 3], norm, batch_size=3, window=5, seed=0)
    bt = s.batch(2)
    assert bt.left.shape[1] == 5 and bt.mask.all()


def test_augmentation_is_identical_over_time_and_across_eyes(data):
    norm = MotorNormalizer.fit(data.motor)
    plain = SequenceSampler(data, [0], norm, batch_size=1, seed=0)
    jitter = SequenceSampler(data, [0], norm, batch_size=1, seed=0,
                             aug=DataConfig(brightness=0.4, contrast=0.4, color=0.3))
    x, y = plain.batch(0), jitter.batch(0)
    # One photometric transform per sequence: the same per-channel affine map at every step and eye.
    for c in range(3):
        src = torch.cat([x.left[0, :, c].flatten(), x.right[0, :, c].flatten()])
        dst = torch.cat([y.left[0, :, c].flatten(), y.right[0, :, c].flatten()])
        keep = (dst > 0.01) & (dst < 0.99)  # unclipped pixels
        A = torch.stack([src[keep], torch.ones_like(src[keep])], 1)
        coef = torch.linalg.lstsq(A, dst[keep][:, None]).solution
        assert (A @ coef - dst[keep][:, None]).abs().max() < 1e-4
    shift = SequenceSampler(data, [0], norm, batch_size=1, seed=0, aug=DataConfig(shift_px=2))
    z = shift.batch(0)
    # Find the shift of frame 0 and check every frame and both eyes moved by the same amount.
    found = None
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            ref = torch.roll(x.left[0, 0], (dy, dx), (-2, -1))[:, 2:-2, 2:-2]
            if torch.allclose(ref, z.left[0, 0, :, 2:-2, 2:-2]):
                found = (dy, dx)
    assert found is not None
    for t in range(x.left.shape[1]):
        for eye in ("left", "right"):
            ref = torch.roll(getattr(x, eye)[0, t], found, (-2, -1))[:, 2:-2, 2:-2]
            assert torch.allclose(ref, getattr(z, eye)[0, t, :, 2:-2, 2:-2])


def test_motor_noise_perturbs_inputs_only_and_is_reproducible(data):
    norm = MotorNormalizer.fit(data.motor)
    s = SequenceSampler(data, [0, 1], norm, batch_size=2, seed=0, aug=DataConfig(motor_noise=0.1))
    clean = SequenceSampler(data, [0, 1], norm, batch_size=2, seed=0)
    a, b, c = s.batch(3), s.batch(3), clean.batch(3)
    assert torch.equal(a.motor, c.motor)                       # targets stay clean
    assert torch.equal(a.motor_in, b.motor_in)                 # same (seed, step): same noise
    d = (a.motor_in - a.motor)
    assert 0.07 < float(d.std()) < 0.13 and c.motor_in is c.motor


def test_start_frame_round_trips_and_puts_the_first_pose_at_the_origin():
    from msarnn.data import MotorNormalizer, from_start_frame, to_start_frame

    rng = np.random.default_rng(0)
    motor = rng.normal(size=(20, 13))
    origin = np.array([0.3, -1.2, 0.7])
    rel = to_start_frame(motor, origin)
    assert np.allclose(from_start_frame(rel, origin), motor)
    assert np.allclose(np.delete(rel, [9, 10, 11], 1), np.delete(motor, [9, 10, 11], 1))
    first = to_start_frame(np.r_[np.zeros(9), origin, 0.1], origin)
    assert np.allclose(first[9:12], 0)
    # a step straight ahead along the start heading is +x in the start frame
    ahead = np.r_[np.zeros(9), origin + [0.5 * np.cos(0.7), 0.5 * np.sin(0.7), 0], 0]
    assert np.allclose(to_start_frame(ahead, origin)[9:12], [0.5, 0, 0])
    assert MotorNormalizer.from_dict({"mean": [0.0] * 13, "std": [1.0] * 13}).base_frame == "world"
    with pytest.raises(ValueError, match="base_frame 'odom' not in"):
        MotorNormalizer.from_dict({"mean": [0.0] * 13, "std": [1.0] * 13, "base_frame": "odom"})


@pytest.mark.parametrize("field,value", [("mean", 1e39), ("std", 1e39), ("mean", float("nan")), ("std", float("inf"))])
def test_normalization_stats_beyond_float32_are_refused_not_overflowed(field, value):
    """A checkpoint whose stats do not fit float32 would normalize to inf/nan silently: refused by name."""
    d = {"mean": [0.0] * 13, "std": [1.0] * 13}
    d[field] = [value] + d[field][1:]
    with pytest.raises(ValueError, match="must be finite float32"):
        MotorNormalizer.from_dict(d)


def _with_keypoints(folder, lengths=(12, 9), shift=0.0):
    from conftest import synthetic_episode
    from dataio.dataset import episode_path, load_episode, write_episode

    for i, T in enumerate(lengths):
        ep = synthetic_episode(200 + i, T)
        kp = np.zeros((T, 2, 1, 2), np.float32)
        kp[..., 0] = np.linspace(0.2, 0.8, T)[:, None, None]
        kp[..., 1] = 0.5 + shift
        kp[0, 1, 0] = np.nan                      # behind the camera at t = 0, right eye
        ep.keypoints_px = kp
        write_episode(episode_path(folder, i), ep)
        assert np.array_equal(load_episode(episode_path(folder, i)).keypoints_px, kp, equal_nan=True)
    return folder


def test_keypoints_travel_with_windows_padding_and_shifts(tmp_path):
    data = load_episodes(_with_keypoints(tmp_path), 8, 16)
    norm = MotorNormalizer.fit(data.motor)
    bt = next(full_sequences(data, [0, 1], norm, batch_size=2))
    assert bt.keypoints.shape == (2, 12, 2, 1, 2)
    assert torch.isnan(bt.keypoints[1, 9:]).all() and torch.isnan(bt.keypoints[0, 0, 1]).all()
    s = SequenceSampler(data, [0, 1], norm, batch_size=2, window=5, seed=0)
    w = s.batch(0).keypoints
    assert w.shape == (2, 5, 2, 1, 2)
    shifted = SequenceSampler(data, [0, 1], norm, batch_size=2, window=0, aug=DataConfig(shift_px=2), seed=4).batch(0)
    plain = SequenceSampler(data, [0, 1], norm, batch_size=2, window=0, seed=4).batch(0)
    d = (shifted.keypoints - plain.keypoints)[0, 3, 0, 0]
    assert torch.allclose(d * torch.tensor([7.0, 15.0]), d.mul(torch.tensor([7.0, 15.0])).round(), atol=1e-4)  # whole pixels


def test_a_dataset_mixing_episodes_with_and_without_keypoints_is_refused(tmp_path):
    _with_keypoints(tmp_path, lengths=(12,))
    from conftest import synthetic_episode
    from dataio.dataset import episode_path, write_episode

    write_episode(episode_path(tmp_path, 5), synthetic_episode(9))
    with pytest.raises(DatasetError, match="keypoints_px"):
        load_episodes(tmp_path, 8, 16)


def test_bad_keypoint_arrays_are_dataset_errors(tmp_path):
    from conftest import synthetic_episode
    from dataio.dataset import episode_path, write_episode

    ep = synthetic_episode(1)
    ep.keypoints_px = np.zeros((5, 2, 1, 2), np.float32)   # wrong length
    with pytest.raises(DatasetError, match="keypoints_px"):
        write_episode(episode_path(tmp_path, 0), ep)


def _with_label_from(folder, first: dict[int, object]):
    from conftest import synthetic_episode
    from dataio.dataset import episode_path, write_episode

    for i in range(3):
        ep = synthetic_episode(40 + i)
        if i in first:
            ep.meta["label_from"] = first[i]
        write_episode(episode_path(folder, i), ep)
    return folder


def test_steps_before_label_from_are_inputs_but_never_targets(tmp_path):
    """studies.dagger's episodes: R_t before `label_from` follow the learner's actions, not the expert's."""
    data = load_episodes(_with_label_from(tmp_path, {1: 5}), 8, 16)
    assert [data.first_target(e) for e in range(3)] == [0, 5, 0]
    norm = MotorNormalizer.fit(data.motor)
    whole = next(full_sequences(data, [0, 1, 2], norm, batch_size=3))
    assert whole.mask[0].all() and whole.mask[2].all()
    assert not whole.mask[1, :5].any() and whole.mask[1, 5:].all()
    assert torch.equal(whole.motor[1, :5], torch.as_tensor(norm.normalize(data.motor[1])[:5]))  # still the inputs
    s = SequenceSampler(data, [1], norm, batch_size=1, window=4, seed=0)
    for step in range(20):  # windows: masked exactly where their absolute step is before 5
        b = s.batch(step)
        starts = [t0 for t0 in range(12 - 4 + 1) if torch.equal(b.motor[0], whole.motor[1, t0:t0 + 4])]
        assert len(starts) == 1
        expected = torch.arange(starts[0], starts[0] + 4) >= 5
        assert torch.equal(b.mask[0], expected)


@pytest.mark.parametrize("bad", [-1, 12, 2.5, True, "3"])
def test_a_bad_label_from_is_a_dataset_error_naming_the_file(tmp_path, bad):
    with pytest.raises(DatasetError, match=r"episode_000000\.npz: meta 'label_from'"):
        load_episodes(_with_label_from(tmp_path, {0: bad}), 8, 16)


def test_the_base_representation_travels_with_the_normalizer_and_model_motors_is_the_online_view():
    from msarnn.data import MotorNormalizer, model_motors
    from robot_hal.odometry import BaseCodec

    norm = MotorNormalizer(mean=np.zeros(13, np.float32), std=np.ones(13, np.float32), base_frame="start",
                           base_repr="velocity")
    assert MotorNormalizer.from_dict(norm.to_dict()).base_repr == "velocity"
    assert "base_repr" not in MotorNormalizer(norm.mean, norm.std, "start").to_dict()   # old checkpoints unchanged
    assert MotorNormalizer.from_dict({"mean": [0.0] * 13, "std": [1.0] * 13}).base_repr == "pose"
    with pytest.raises(ValueError, match=r"base_repr 'speed' not in \['pose', 'velocity'\]"):
        MotorNormalizer.from_dict({"mean": [0.0] * 13, "std": [1.0] * 13, "base_repr": "speed"})
    rng = np.random.default_rng(3)
    motors = [np.cumsum(rng.normal(size=(T, 13)) * 0.01, 0) for T in (5, 9)]
    for frame, rep in [("start", "velocity"), ("start", "pose"), ("world", "velocity")]:
        seen = model_motors(motors, frame, rep)
        for m, s in zip(motors, seen):
            codec = BaseCodec(frame, rep)
            assert s.dtype == np.float32
            assert np.allclose(s, np.stack([codec.encode(row) for row in m]), atol=1e-6)


def test_zoom_out_shrinks_the_scene_about_the_centre_and_the_keypoints_follow():
    from msarnn.augment import augment as _augment, zoom_out
    from msarnn.config import DataConfig

    f = torch.zeros(3, 2, 3, 32, 64)
    f[:, :, :, 10:12, 40:44] = 1.0                                   # a bright object off-centre
    kp = np.zeros((3, 2, 1, 2), np.float32)
    kp[..., 0], kp[..., 1] = 10.5 / 31, 41.5 / 63
    out, k = zoom_out(f, 0.5, kp)
    ys, xs = np.where(out[0, 0, 0].numpy() > 0.2)
    assert abs(ys.mean() / 31 - k[0, 0, 0, 0]) < 0.02 and abs(xs.mean() / 63 - k[0, 0, 0, 1]) < 0.02
    assert abs(k[0, 0, 0, 0] - 0.5) < abs(kp[0, 0, 0, 0] - 0.5)      # nearer the centre, half as far
    assert (out[0, 0, 0] > 0.2).sum() < (f[0, 0, 0] > 0.2).sum()     # and smaller
    assert zoom_out(f, 1.0, kp)[0] is f
    # the draws of a config without zoom are unchanged, with it the same seed gives the same zoom
    plain = _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2))[0]
    zoomed = _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2, zoom_out=0.5))[0]
    again = _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2, zoom_out=0.5))[0]
    assert torch.equal(zoomed, again) and not torch.equal(plain, zoomed)
    assert torch.equal(plain, _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2))[0])


def test_zoom_out_about_a_focus_above_the_image_moves_the_scene_up_along_rays_from_the_focus():
    """[data] zoom_focus: a camera pitched down that backs off sees the scene shrink towards the horizon above
    the frame (PybulletRobot.drive_focus), not towards the image centre: the object moves up and towards the
    focus, on the ray from the focus, by the scale, and the keypoints follow to a fraction of a pixel."""
    from msarnn.augment import augment as _augment, zoom_out
    from msarnn.config import DataConfig

    f = torch.zeros(2, 2, 3, 32, 64)
    f[:, :, :, 18:21, 44:48] = 1.0                                   # below and right of the centre
    kp = np.zeros((2, 2, 1, 2), np.float32)
    kp[..., 0], kp[..., 1] = 19.0 / 31, 45.5 / 63
    focus = (-0.34, 0.5)
    out, k = zoom_out(f, 0.6, kp, focus)
    mass = out[0, 0, 0].numpy()
    ys, xs = np.indices(mass.shape)
    row, col = (ys * mass).sum() / mass.sum() / 31, (xs * mass).sum() / mass.sum() / 63
    assert abs(row - k[0, 0, 0, 0]) < 0.01 and abs(col - k[0, 0, 0, 1]) < 0.01      # the keypoint follows
    s = (k[0, 0, 0] - focus) / (kp[0, 0, 0] - focus)                # one scale on both axes, about the focus
    assert s[0] == pytest.approx(s[1], abs=0.02) and s[0] == pytest.approx(0.6, abs=0.03)
    assert k[0, 0, 0, 0] < kp[0, 0, 0, 0] - 0.2                     # well up the frame ...
    centred = zoom_out(f, 0.6, kp)[1]
    assert centred[0, 0, 0, 0] > 0.5                                 # ... where the centre zoom keeps it low
    assert zoom_out(f, 1.0, kp, focus)[0] is f
    # the focus is the config's: the same drawn scale, about another point
    a = _augment(f, np.random.default_rng(4), DataConfig(zoom_out=0.5), kp)[1][0, 0, 0]
    b = _augment(f, np.random.default_rng(4), DataConfig(zoom_out=0.5, zoom_focus=focus), kp)[1][0, 0, 0]
    ratio = (b - focus) / (kp[0, 0, 0] - focus)
    assert ratio[0] < 0.999 and ratio[0] == pytest.approx(ratio[1], abs=0.04) and b[0] < a[0]


def test_backdrop_paints_one_static_rectangle_that_covers_no_keypoint():
    """[data] backdrop: one random-colour rectangle, the same in every frame and both eyes, never over a
    task keypoint in any frame; seeded; a config without it draws exactly as before."""
    from msarnn.config import DataConfig
    from msarnn.augment import augment as _augment, paint_backdrop

    f = torch.full((4, 2, 3, 32, 64), 0.5)
    kp = np.zeros((4, 2, 2, 2), np.float32)
    kp[:, :, 0] = (0.3, 0.3)
    kp[:, :, 1] = np.linspace(0.6, 0.8, 4)[:, None, None] * np.array([1.0, 1.0])   # a keypoint that moves
    painted = 0
    for seed in range(30):
        out = paint_backdrop(f, np.random.default_rng(seed), kp)
        changed = (out != f).any(dim=2)                                  # (T, 2, H, W)
        if not changed.any():
            continue
        painted += 1
        assert torch.equal(changed[0, 0], changed[-1, 1])               # static, both eyes alike
        rows, cols = np.where(changed[0, 0].numpy())
        assert 0.15 <= (np.ptp(rows) + 1) / 32 <= 0.65 and 0.15 <= (np.ptp(cols) + 1) / 64 <= 0.65
        for r, c in kp.reshape(-1, 2):                                   # no keypoint under it
            assert not changed[0, 0, int(round(r * 31)), int(round(c * 63))]
    assert painted >= 25
    assert torch.equal(paint_backdrop(f, np.random.default_rng(3), kp), paint_backdrop(f, np.random.default_rng(3), kp))
    covered = np.zeros((1, 2, 64, 2), np.float32)                       # keypoints everywhere: no place for it
    covered[0, :, :, 0], covered[0, :, :, 1] = np.linspace(0, 1, 8).repeat(8)[None], np.tile(np.linspace(0, 1, 8), 8)[None]
    assert torch.equal(paint_backdrop(f[:1], np.random.default_rng(0), covered), f[:1])
    plain = _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2))[0]
    assert torch.equal(plain, _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2, backdrop=0.0))[0])
    assert not torch.equal(plain, _augment(f, np.random.default_rng(4), DataConfig(brightness=0.2, backdrop=1.0), kp)[0])


def test_backdrop_probability_is_validated():
    from msarnn.config import ConfigError, DataConfig, TrainConfig, validate

    with pytest.raises(ConfigError, match=r"\[data\] backdrop must be a probability in \[0, 1\], got 1.5"):
        validate(TrainConfig(data=DataConfig(backdrop=1.5)))


def test_command_targets_are_the_commands_sent_one_step_earlier():
    from msarnn.data import command_targets

    states = np.arange(12, dtype=np.float32).reshape(4, 3)
    commands = states + 100
    y = command_targets(states, commands)
    assert np.array_equal(y[0], states[0]) and np.array_equal(y[1:], commands[:-1])
    with pytest.raises(ValueError, match="must both be"):
        command_targets(states, commands[:3])


def test_command_mode_trains_towards_the_commands_and_feeds_the_states(tmp_path):
    """[data] target = "command": the batches' targets are the commands sent a step earlier, the motor inputs
    stay the observed states (plus the same noise a state-target batch of the same seed and step gets)."""
    from msarnn.data import command_targets, model_motors, use_command_targets

    folder = offset_commands(write_synthetic_dataset(tmp_path / "d", n=4, T=12), 0.3, 5)
    data = load_episodes(folder, 8, 16)
    states = [m.copy() for m in data.motor]
    use_command_targets(data, "start", "pose", folder)
    data.motor = model_motors(data.motor, "start", "pose")
    for e in range(len(data)):
        want = model_motors([command_targets(states[e], data.commands[e])], "start", "pose")[0]
        assert np.allclose(data.target(e), want)
        assert np.allclose(data.target(e)[1:, 5], states[e][:-1, 5] + 0.3, atol=1e-5)
    norm = MotorNormalizer.fit(data.motor, base_frame="start")
    aug = DataConfig(motor_noise=0.1, motor_offset_noise=0.1)
    batch = SequenceSampler(data, [0, 1, 2, 3], norm, batch_size=2, aug=aug, seed=2).batch(1)
    plain_data = load_episodes(folder, 8, 16)
    plain_data.motor = model_motors(plain_data.motor, "start", "pose")
    plain = SequenceSampler(plain_data, [0, 1, 2, 3], norm, batch_size=2, aug=aug, seed=2).batch(1)
    assert torch.allclose(batch.motor_in, plain.motor_in)            # inputs: the states, the same noise
    assert not torch.allclose(batch.motor, plain.motor)
    lifted = (batch.motor - plain.motor)[:, 1:, 5] * float(norm.std[5])
    assert torch.allclose(lifted - (plain.motor[:, :-1, 5] - plain.motor[:, 1:, 5]) * float(norm.std[5]),
                          torch.full_like(lifted, 0.3), atol=1e-4)
    val = next(full_sequences(data, [0, 1], norm, batch_size=2))
    assert torch.allclose(val.motor_in, next(full_sequences(plain_data, [0, 1], norm, batch_size=2)).motor)


def test_command_mode_with_a_velocity_base_trains_towards_the_commanded_displacement(tmp_path):
    """With base_repr = "velocity" the base target is the step from the state observed a step earlier to the
    commanded pose (what the online decode turns back into that command), not the step between commands."""
    from msarnn.data import use_command_targets
    from robot_hal.odometry import base_step

    folder = offset_commands(write_synthetic_dataset(tmp_path / "d", n=3, T=12), 0.02, 9)
    data = load_episodes(folder, 8, 16)
    states = [m.copy() for m in data.motor]
    use_command_targets(data, "start", "velocity", folder)
    for e in range(len(data)):
        y = data.target(e)
        assert np.allclose(y[0, 9:12], 0)
        assert np.allclose(y[1:, 9:12], base_step(states[e][:-1, 9:12], data.commands[e][:-1, 9:12]), atol=1e-6)
        assert np.allclose(y[1:, :9], data.commands[e][:-1, :9])


def test_command_mode_needs_episodes_with_commands(data):
    from msarnn.data import use_command_targets

    data.commands = None
    with pytest.raises(DatasetError, match=r"somewhere: these episodes hold no commanded targets.*target = 'state'"):
        use_command_targets(data, "start", "pose", "somewhere")
