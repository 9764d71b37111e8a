"""sim.tempo and PacedMove: a demonstration's drive at its own speed and pauses, same path, same goal."""
import dataclasses

import numpy as np
import pytest

from sim.experts import steps_for
from sim.phases import CruiseMove, JointMove, PacedMove, cruise_fractions
from sim.tempo import CRUISE_RAMP_STEPS, CRUISE_SPEED, PAUSE_BEFORE, PAUSE_DURING, SPEED_SCALE, Tempo, draw_cruise_tempo, draw_tempo


class _Ctx:
    lower, upper = np.full(13, -10.0), np.full(13, 10.0)
    max_step = np.full(13, 0.05)
    dt = 0.1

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


def test_cruise_draws_are_seeded_in_range_and_leave_the_other_draws_alone():
    a = [draw_cruise_tempo(np.random.default_rng([3, i])) for i in range(100)]
    assert a == [draw_cruise_tempo(np.random.default_rng([3, i])) for i in range(100)]
    assert all(t.cruise and CRUISE_SPEED[0] <= t.cruise_speed <= CRUISE_SPEED[1] and t.speed_scale == 1.0 for t in a)
    assert all(t.reach == "arrive" for t in a) and draw_cruise_tempo(np.random.default_rng(0), "set_off").reach == "set_off"
    assert len({t.cruise_speed for t in a}) > 80 and "cruise_speed" in a[0].to_dict()
    # a min-jerk tempo keeps the metadata of collections made before cruises existed
    assert "cruise_speed" not in draw_tempo(np.random.default_rng(0)).to_dict() and not Tempo().cruise


def test_a_cruise_speed_range_is_drawn_from_and_a_bad_one_is_refused():
    fast = [draw_cruise_tempo(np.random.default_rng([3, i]), speed=(0.14, 0.22)) for i in range(50)]
    assert all(0.14 <= t.cruise_speed <= 0.22 for t in fast) and max(t.cruise_speed for t in fast) > CRUISE_SPEED[1]
    assert draw_cruise_tempo(np.random.default_rng(7), speed=CRUISE_SPEED) == draw_cruise_tempo(np.random.default_rng(7))
    for bad in ((0.2, 0.1), (0.01, 0.1), (0.1, 0.5), (0.1,), ("0.1", 0.2), (True, 0.2)):
        with pytest.raises(ValueError, match="allowed two speeds lo ≤ hi in 0.02 .. 0.4 m/s"):
            draw_cruise_tempo(np.random.default_rng(0), speed=bad)


def test_cruise_fractions_rise_hold_and_fall():
    s = cruise_fractions(40, 8)
    v = np.diff(np.concatenate([[0.0], s]))
    assert s[-1] == 1.0 and np.all(v > 0)
    assert np.allclose(v[12:28], v[20]) and v[0] < 0.1 * v[20] and v[-1] < 0.1 * v[20]   # cruise, ramps at rest
    assert np.all(np.diff(cruise_fractions(5, 8)) > 0)                                    # shorter than two ramps
    with pytest.raises(ValueError, match="steps"):
        cruise_fractions(0, 8)


def _drive_goal(dx):
    g = np.linspace(-0.5, 0.5, 13)
    g[9:12] = [dx, 0.0, 0.0]
    return g


@pytest.mark.parametrize("reach", ["arrive", "set_off"])
@pytest.mark.parametrize("dx", [0.3, 0.6, 1.2])
def test_a_cruise_drives_at_its_speed_so_its_duration_grows_with_the_distance(dx, reach):
    q, goal = np.zeros(13), _drive_goal(dx)
    move = JointMove("drive", lambda ctx, q: goal, speed=0.5)
    path = CruiseMove(move, Tempo(cruise_speed=0.1, pause_before=2, reach=reach)).plan(_Ctx(), q)
    x = np.concatenate([[0.0], path[:, 9]])
    v = np.diff(x) / 0.1
    assert np.allclose(path[-1], goal) and np.all(path[:2] == 0)
    moving = np.where(v > 1e-6)[0]
    assert moving[0] == 2 and abs(v.max() - 0.1) < 0.01                          # cruises at 0.1 m/s
    assert abs((moving[-1] - moving[0] + 1) - (dx / 0.01 + CRUISE_RAMP_STEPS)) <= 1  # duration ∝ distance
    arm = np.abs(np.diff(np.vstack([q, path])[:, :9], axis=0))
    assert np.all(arm <= 0.05 * 0.5 + 1e-12)                                       # the arm at the drive's speed
    arm_moving = np.where(np.any(arm > 1e-12, axis=1))[0]
    arm_steps = steps_for(goal[np.r_[0:9, 12]], np.full(10, 0.05 * 0.5))           # the arm's own min-jerk time
    assert arm_moving[-1] - arm_moving[0] + 1 == arm_steps
    if reach == "set_off" or arm_steps >= len(path) - 2:                           # set off together
        assert arm_moving[0] == 2
    else:                                                                          # reach as the base arrives
        assert arm_moving[-1] == moving[-1] == len(path) - 1 and arm_moving[0] > 2


@pytest.mark.parametrize("offset", [-0.06, 0.05])
def test_a_cruise_stops_off_the_mark_by_its_stop_offset_with_the_same_arm_goal(offset):
    q, goal = np.zeros(13), _drive_goal(0.7)
    goal[10] = 0.3                                                           # a way with a lateral part
    move = JointMove("drive", lambda ctx, q: goal, speed=0.5)
    path = CruiseMove(move, Tempo(cruise_speed=0.12, stop_offset=offset)).plan(_Ctx(), q)
    way = np.array([0.7, 0.3]) / np.hypot(0.7, 0.3)
    assert np.allclose(path[-1, 9:11], goal[9:11] + offset * way)           # further (or short) along the way
    assert np.allclose(path[-1, :9], goal[:9]) and np.isclose(path[-1, 12], goal[12])
    plain = CruiseMove(move, Tempo(cruise_speed=0.12)).plan(_Ctx(), q)
    assert np.allclose(plain[-1], goal)
    d = [draw_cruise_tempo(np.random.default_rng([4, i]), stop_jitter=0.06) for i in range(50)]
    assert all(abs(t.stop_offset) <= 0.06 for t in d) and len({t.stop_offset for t in d}) > 40
    # the draws before the offset are those of a collection without one
    assert [dataclasses.replace(t, stop_offset=0.0) for t in d] == [draw_cruise_tempo(np.random.default_rng([4, i])) for i in range(50)]


def test_a_cruise_pauses_where_the_tempo_says_and_goes_on():
    q, goal = np.zeros(13), _drive_goal(0.8)
    move = JointMove("drive", lambda ctx, q: goal, speed=0.5)
    path = CruiseMove(move, Tempo(cruise_speed=0.12, pause_during=6, pause_at=0.25)).plan(_Ctx(), q)
    v = np.diff(np.concatenate([[0.0], path[:, 9]]))
    still = np.where(v[5:] < 1e-9)[0] + 5
    first = still[0]
    assert np.all(v[first:first + 6] < 1e-9) and np.isclose(path[first, 9], 0.2)  # a stop at 25 % of the way
    assert np.isclose(path[-1, 9], 0.8) and v[first + 6:].max() > 0.011
    with pytest.raises(ValueError, match="cruise"):
        CruiseMove(move, Tempo())


@pytest.mark.parametrize("bad, match", [({"speed_scale": 0}, "speed_scale"), ({"cruise_speed": 0.9}, "cruise_speed"),
                                        ({"cruise_speed": 0.01}, "cruise_speed"),
                                        ({"cruise_speed": 0.1, "reach": "later"}, "reach"),
                                        ({"stop_offset": 0.05}, "stop_offset"),
                                        ({"cruise_speed": 0.1, "stop_offset": 0.2}, "stop_offset"), ({"pause_before": -1}, "pause_before"),
                                        ({"pause_during": 1.5}, "pause_during"), ({"pause_at": 1.0}, "pause_at")])
def test_bad_tempos_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        Tempo(**bad)
