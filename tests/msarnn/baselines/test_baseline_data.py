import numpy as np
import torch
from conftest import write_synthetic_dataset

from msarnn.baselines.data import ChunkSampler, fixed_batches
from msarnn.data import MotorNormalizer, load_episodes


def _sampler(tmp_path, **kw):
    data = load_episodes(write_synthetic_dataset(tmp_path / "d", n=3, T=12), 16, 32)
    norm = MotorNormalizer.fit(data.motor)
    args = dict(batch_size=4, n_obs=1, horizon=5, first_offset=0, seed=1)
    args.update(kw)
    return data, norm, ChunkSampler(data, [0, 1, 2], norm, **args)


def test_act_samples_are_the_next_k_targets_with_padding(tmp_path):
    data, norm, s = _sampler(tmp_path)
    frames, state, actions, is_pad, _ = s.sample(0, 9)
    m = norm.normalize(data.motor[0])
    assert frames.shape == (1, 2, 3, 16, 32) and state.shape == (1, 13) and actions.shape == (5, 13)
    np.testing.assert_allclose(state[0], m[9])
    np.testing.assert_allclose(actions[:2], m[10:12])            # R_{t+1}, R_{t+2}
    np.testing.assert_allclose(actions[2:], np.repeat(m[11:12], 3, 0))   # the last state repeats ...
    assert is_pad.tolist() == [False, False, True, True, True]    # ... and is masked
    assert len(s) == 3 * 11                                       # every t with a target after it


def test_dp_samples_start_at_the_oldest_observation(tmp_path):
    data, norm, s = _sampler(tmp_path, n_obs=2, horizon=4, first_offset=-1)
    m = norm.normalize(data.motor[1])
    frames, state, actions, is_pad, _ = s.sample(1, 0)
    np.testing.assert_allclose(state, m[[0, 0]])                  # the first observation repeats before the start
    np.testing.assert_allclose(actions, m[[0, 1, 2, 3]])          # a_{t-1} = R_t (clamped), a_t = R_{t+1}, ...
    frames, state, actions, is_pad, _ = s.sample(1, 5)
    np.testing.assert_allclose(state, m[[4, 5]])
    np.testing.assert_allclose(actions, m[[5, 6, 7, 8]])


def test_batches_are_a_function_of_seed_and_step(tmp_path):
    _, _, s = _sampler(tmp_path)
    a, b, c = s.batch(3), s.batch(3), s.batch(4)
    assert torch.equal(a.actions, b.actions) and not torch.equal(a.actions, c.actions)
    assert a.left.shape == (4, 1, 3, 16, 32) and a.is_pad.shape == (4, 5)
    v1 = [x.actions for x in fixed_batches(s, 2, 4)]
    v2 = [x.actions for x in fixed_batches(s, 2, 4)]
    assert len(v1) == 2 and all(torch.equal(x, y) for x, y in zip(v1, v2))
