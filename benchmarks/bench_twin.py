#!/usr/bin/env python3
"""Time the digital twin's pieces on this machine; prints medians.

    .venv/bin/python benchmarks/bench_twin.py            # ~1 minute on 2 cores
    .venv/bin/python benchmarks/bench_twin.py --quick    # fewer repetitions

Measured: a stereo pair at 256×128 (TinyRenderer without/with shadows, EGL when its plugin loads),
one control tick of physics (24 substeps at 240 Hz + the ruckig servo, no rendering), one ruckig
servo tick alone, one warm-started IK call, and the real-time factor of a 150-tick (15 s) rollout
with rendering (simulated seconds per wall-clock second; > 1 is faster than real time).
The scene is the robot, the floor and the kitchen table of urdf/objects with a few primitives on it.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pybullet

from robot_hal.interface import ARM, BASE_X
from robot_hal.pybullet_robot import PyBulletRobot, RenderSettings
from robot_hal.urdf_spec import HOME_POSE

START = HOME_POSE.copy()
START[BASE_X] = -0.5  # the robot starts 0.5 m behind its working pose
TABLE = Path(__file__).resolve().parents[1] / "urdf" / "objects" / "table.urdf"


def make_scene(render: bool = True, settings: RenderSettings | None = None) -> PyBulletRobot:
    robot = PyBulletRobot(render=render, render_settings=settings)
    c = robot.client
    if TABLE.exists():
        c.loadURDF(str(TABLE), basePosition=[0.62, 0.0, 0.0], useFixedBase=True)
    for k, (x, y) in enumerate(((0.55, 0.1), (0.7, -0.15), (0.5, -0.25))):
        shape = c.createVisualShape(pybullet.GEOM_CYLINDER, radius=0.04, length=0.1, rgbaColor=[0.8, 0.2 * k, 0.1, 1])
        col = c.createCollisionShape(pybullet.GEOM_CYLINDER, radius=0.04, height=0.1)
        c.createMultiBody(0.2, col, shape, basePosition=[x, y, 0.77])
    robot.reset(START)
    return robot


def median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def wiggle(k: int) -> np.ndarray:
    """A smooth 13-D target sequence: arm joints on a 0.5 Hz sine, the base driving 0.5 m forward
    to the table (paper, section IV) over the first 10 s and back every 30 s."""
    t = START.copy()
    t[ARM] += 0.2 * np.sin(2 * np.pi * 0.5 * 0.1 * k)
    t[BASE_X] += 0.5 * min(k % 300, 300 - k % 300, 100) / 100
    return t


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    n = 10 if ap.parse_args(argv).quick else 40

    robot = make_scene()
    print(f"stereo pair 256x128, TinyRenderer, no shadows: {median_ms(robot.render_stereo, n):7.2f} ms")
    robot.set_render_settings(RenderSettings(shadow=True))
    print(f"stereo pair 256x128, TinyRenderer, shadows:    {median_ms(robot.render_stereo, n):7.2f} ms")
    robot.close()
    try:
        robot = make_scene(settings=RenderSettings(renderer="egl"))
        robot.render_stereo()
        print(f"stereo pair 256x128, EGL:                      {median_ms(robot.render_stereo, n):7.2f} ms")
        robot.close()
    except RuntimeError as e:
        print(f"stereo pair 256x128, EGL: not available ({e})")

    robot = make_scene(render=False)
    ticks = iter(range(10**6))
    print(f"physics per control tick (24 substeps + servo): {median_ms(lambda: robot.command(wiggle(next(ticks))), 3 * n):7.2f} ms")
    servo = robot.servo
    servo.reset(START)
    step_times = []
    for k in range(3 * n):
        servo.set_target(wiggle(k))
        for _ in range(servo.ticks_per_period):
            t0 = time.perf_counter()
            servo.step()
            step_times.append(time.perf_counter() - t0)
    print(f"ruckig servo tick (13 DoF):                     {1e6 * statistics.median(step_times):7.1f} us "
          f"(first tick after a new target: {1e6 * statistics.median(step_times[::servo.ticks_per_period]):.1f} us)")
    robot.close()

    try:
        from sim.kinematics import ArmKinematics

        arm = ArmKinematics()
        rng = np.random.default_rng(0)
        goals = [arm.fk(np.clip(HOME_POSE[ARM] + rng.uniform(-0.3, 0.3, 7), arm.lower, arm.upper)) for _ in range(n)]
        it = iter(goals)
        print(f"IK (pose, warm start at home):                  {median_ms(lambda: arm.ik(next(it), HOME_POSE[ARM]), n):7.2f} ms")
    except ImportError as e:  # torch / pytorch-kinematics missing
        print(f"IK: not available ({e})")

    robot = make_scene()
    t0 = time.perf_counter()
    for k in range(150):
        robot.command(wiggle(k))
        robot.observe()
    wall = time.perf_counter() - t0
    print(f"150-tick rollout with rendering: {wall:.2f} s wall for {robot.sim_time:.1f} s simulated "
          f"-> real-time factor {robot.sim_time / wall:.2f}")
    robot.close()


if __name__ == "__main__":
    main()
