"""PyBullet's start-up lines are silenced: a process that builds the twin prints only its own output."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_importing_and_connecting_prints_nothing_of_pybullets_own():
    code = ("from sim.world import World, WorldConfig\n"
            "from robot_hal.pybullet_robot import PyBulletRobot\n"
            "w = World(WorldConfig(task='take_kettle', seed=0, render=False)); w.reset(); w.close()\n"
            "r = PyBulletRobot(render=False); r.close()\n"
            "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "ok\n" and out.stderr == "", (out.stdout, out.stderr)
