"""sim.tempo and PacedMove: a demonstration's drive at its own speed and pauses, same path, same goal."""
import numpy as np
import pytest

from sim.phases import JointMove, PacedMove
from sim.tempo import PAUSE_BEFORE, PAUSE_DURING, SPEED_SCALE, Tempo, draw_tempo


class _Ctx:
    lower, upper = np.full(13, -10.0), np.full(13, 10.0)
    max_step = np.full(13, 0.05)

    def step_rate(self, speed):
        return self.max_step * speed


def test_draws_are_seeded_in_range_and_vary():
    a = [draw_tempo(np.random.default_rng([3, i])) for i in range(200)]
    assert a == [draw_tempo(np.random.default_rng([3, i])) for i in range(200)]
    assert all(SPEED_SCALE[0] <= t.speed_scale <= SPEED_SCALE[1] for t in a)
    assert all(PAUSE_BEFORE[0] <= t.pause_before <= PAUSE_BEFORE[1] and t.pause_during <= PAUSE_DURING[1] for t in a)
    assert 0.3 < np.mean([t.pause_during > 0 for t in a]) < 0.7
    assert len({t.speed_scale for t in a}) > 150 and Tempo().fixed and not a[0].fixed


def test_a_paced_move_pauses_then_reaches_the_same_goal_within_the_step_limit():
    q, goal = np.zeros(13), np.linspace(-1, 1, 13)
    move = JointMove("drive", lambda ctx, q: goal, speed=0.5)
    plain = move.plan(_Ctx(), q)
    tempo = Tempo(speed_scale=0.75, pause_before=4, pause_during=5, pause_at=0.4)
    path = PacedMove(move, tempo).plan(_Ctx(), q)
    assert np.array_equal(path[:4], np.zeros((4, 13)))                       # still before setting off
    assert np.allclose(path[-1], goal) and np.allclose(plain[-1], goal)
    steps = np.abs(np.diff(np.vstack([q, path]), axis=0))
    assert np.all(steps <= 0.05 * 0.5 * 0.75 + 1e-12)                       # slower than the plain move allows
    rest = np.where(np.all(steps < 1e-12, axis=1))[0]
    mid = rest[rest >= 4]
    assert len(mid) == 5 and np.allclose(path[mid[0]], 0.4 * goal)          # the pause, at 40 % of the way
    assert len(path) > len(plain) + 9
    # the tempo only re-times the move: every target lies on the straight joint-space segment to the goal
    frac = path @ goal / (goal @ goal)
    assert np.allclose(path, frac[:, None] * goal[None, :]) and np.all(np.diff(frac) >= -1e-12)


@pytest.mark.parametrize("bad, match", [({"speed_scale": 0}, "speed_scale"), ({"pause_before": -1}, "pause_before"),
                                        ({"pause_during": 1.5}, "pause_during"), ({"pause_at": 1.0}, "pause_at")])
def test_bad_tempos_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        Tempo(**bad)
