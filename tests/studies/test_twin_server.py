"""The deployment rehearsal on the loopback: the twin served by robot_hal.zmq_server, evaluated through
RealRobotDriver (studies.remote_eval), writing the in-process episode record; serve-twin's bad input."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("zmq")

from robot_hal.zmq_server import RobotServer  # noqa: E402
from studies.remote_eval import run_remote_eval  # noqa: E402
from studies.rollout import run_scenario_episode  # noqa: E402
from studies.scenario import load_scenario  # noqa: E402
from studies.twin_server import TwinEpisodes  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _short_scenario(folder: Path, horizon: int = 12) -> Path:
    p = folder / "short.toml"
    p.write_text(f'extends = "{ROOT / "scenarios/take_kettle/nominal.toml"}"\nname = "nominal"\n'
                 f'episodes = 2\nhorizon = {horizon}\n')
    return p


def _robot_config(folder: Path, address: str) -> Path:
    p = folder / "robot.toml"
    p.write_text((ROOT / "configs/real_robot.twin.toml").read_text()
                 .replace('"tcp://127.0.0.1:5555"', f'"{address}"')
                 .replace('"../urdf/', f'"{ROOT}/urdf/').replace('"twin_calibration.toml"', f'"{ROOT}/configs/twin_calibration.toml"')
                 .replace("timeout_s = 0.5 ", "timeout_s = 2.0 "))
    return p


def test_networked_expert_episode_writes_the_in_process_record_and_matches_its_stages(tmp_path):
    scn_path = _short_scenario(tmp_path)
    scn = load_scenario(scn_path)
    server = RobotServer(TwinEpisodes(scn, render=True), bind="tcp://127.0.0.1:*")
    server.start()
    try:
        rows = run_remote_eval(_robot_config(tmp_path, server.address), "expert", scn_path, tmp_path / "out",
                               episodes=1, quiet=True)
    finally:
        server.shutdown()
        server.backend.close()
    recs = [json.loads(line) for line in (tmp_path / "out" / "episodes.jsonl").read_text().splitlines()]
    assert len(recs) == 1 and rows
    net = recs[0]
    local = run_scenario_episode(scn.episode(0), "expert", "expert")
    assert set(local) <= set(net) and set(net) - set(local) == {"link", "fingerprints"}
    for key in ("task", "condition", "episode", "seed", "horizon", "start_distance", "lateral_offset"):
        assert net[key] == local[key], key
    assert net["latency_ms"]["n"] == 12 and net["link"]["observe_rtt"]["n"] >= 12
    assert net["movement_distance_m"] > 0.01 and local["movement_distance_m"] > 0.01  # the base drove, over the network
    assert server.stats["targets"] == 12 and not server.stats["rejected"]
    assert (tmp_path / "out" / "report.md").exists()


def test_the_shipped_twin_config_and_calibration_load_and_match_the_twin():
    from robot_hal.pybullet_robot import CAMERA_HFOV_DEG
    from robot_hal.real_driver import RealRobotDriver

    driver = RealRobotDriver.from_config(ROOT / "configs/real_robot.twin.toml")
    assert driver.missing() == [] and type(driver.transport).__name__ == "ZmqTransport"
    assert driver.config.transport.address == "tcp://127.0.0.1:5555"
    import math

    fx = (driver.spec.camera_width / 2) / math.tan(math.radians(CAMERA_HFOV_DEG) / 2)
    assert driver.calibration.left.K[0, 0] == pytest.approx(fx)
    baseline = driver.calibration.left.T_base_camera[1, 3] - driver.calibration.right.T_base_camera[1, 3]
    assert baseline == pytest.approx(driver.spec.stereo_baseline)
    driver.close()


def test_serve_twin_refuses_an_open_address_without_keys_in_one_line():
    proc = subprocess.run([sys.executable, "-m", "msarnn.cli", "serve-twin", "--scenario",
                           str(ROOT / "scenarios/take_kettle/nominal.toml"), "--bind", "tcp://0.0.0.0:5599"],
                          capture_output=True, text=True, timeout=120, cwd=str(ROOT))
    assert proc.returncode == 2
    err = [line for line in proc.stderr.splitlines() if line.startswith("msarnn serve-twin: error:")]
    assert len(err) == 1 and "without authentication" in err[0] and "make-keys" in err[0]


def test_a_server_of_another_task_is_refused_before_the_first_command(tmp_path):
    """A take_kettle server and an open_microwave scenario (both named "nominal") recorded an
    open_microwave row at 100%: the client now compares what the welcome announces before it resets."""
    from robot_hal.transport import TransportError

    kettle = load_scenario(_short_scenario(tmp_path))
    other = tmp_path / "microwave.toml"
    other.write_text(f'extends = "{ROOT / "scenarios/open_microwave/nominal.toml"}"\nname = "nominal"\nepisodes = 1\nhorizon = 5\n')
    server = RobotServer(TwinEpisodes(kettle, render=False), bind="tcp://127.0.0.1:*")
    server.start()
    try:
        with pytest.raises(TransportError) as e:
            run_remote_eval(_robot_config(tmp_path, server.address), "expert", other, tmp_path / "out", quiet=True)
    finally:
        server.shutdown()
        server.backend.close()
    msg = str(e.value)
    assert "\n" not in msg and "serves another scenario" in msg
    assert "task 'take_kettle' (expected 'open_microwave')" in msg and "scenario_fingerprint" in msg
    assert server.epoch == 0 and server.stats["targets"] == 0  # no reset, no target: nothing was commanded
    assert not (tmp_path / "out" / "episodes.jsonl").exists()
