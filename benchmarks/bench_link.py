"""The robot link over the loopback: observation round trip, command latency, jitter, server CPU.

    .venv/bin/python benchmarks/bench_link.py                       # 30 s per row, twin server, raw + JPEG
    .venv/bin/python benchmarks/bench_link.py --seconds 10 --images raw

Rows 1-2 (servo on the robot, what ships): a robot server (robot_hal.zmq_server) runs in its own
process with the twin behind it (studies.twin_server.TwinEpisodes, rendering both eyes each period);
this process runs RealRobotDriver over ZmqTransport at 10 Hz on the monotonic clock — command a
small sine on arm j1, sleep out the period, observe (joint state + stereo pair) — and prints
  * observe round trip [ms]: request sent -> reply decoded, images included (median, p99);
  * command latency [ms]: target sent -> the server starts applying it (server side, same clock);
  * target arrival jitter at the server [ms]: |interval - 100 ms| (median, p99);
  * control periods per second the server achieved x 24 = setpoints per second the twin's servo ran;
  * server CPU: its process CPU time / wall time [% of one core], the twin's physics and rendering
    included (tick = one control period of the twin with rendering, median ms).
Row 3 (servo on the policy computer, the alternative): RealRobotDriver's own 240 Hz stream thread
sends every setpoint over ZeroMQ to a sink process, which timestamps arrivals: achieved rate and
arrival jitter |interval - 4.17 ms| (median, p99) and the share of intervals > 2 ticks.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PERIOD = 0.1
SERVO_HZ = 240.0


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _drive_sine(driver, q0, seconds: float, observe: bool) -> int:
    """Command a 0.2 Hz sine on joint 0 around q0 at the control rate for `seconds` (paced on the
    monotonic clock, catching up after an overrun); observe after each command if asked. Returns the steps."""
    steps = int(seconds / PERIOD)
    deadline = time.monotonic() + PERIOD
    for k in range(steps):
        target = q0.copy()
        target[0] += 0.1 * np.sin(2 * np.pi * 0.2 * k * PERIOD)
        driver.command(target)
        now = time.monotonic()
        if now < deadline:
            time.sleep(deadline - now)
            deadline += PERIOD
        else:
            deadline = now + PERIOD
        if observe:
            driver.observe()
    return steps

def _pct(a, q):
    return float(np.percentile(np.asarray(a) * 1e3, q)) if len(a) else float("nan")


# ------------------------------------------------------------------ child processes
def serve(address: str, scenario: str, stats_path: str, seconds: float) -> None:
    from robot_hal.zmq_server import RobotServer
    from studies.scenario import load_scenario
    from studies.twin_server import TwinEpisodes

    server = RobotServer(TwinEpisodes(load_scenario(scenario)), bind=address)
    print(server.address, flush=True)
    arrivals: list[float] = []
    orig = server._on_target

    def on_target(ident, msg, now):
        arrivals.append(now)
        orig(ident, msg, now)

    server._on_target = on_target
    import signal

    signal.signal(signal.SIGTERM, lambda *_: server._stop.set())  # the parent's terminate(): stop, write stats
    server.serve(duration=seconds)
    s = server.stats
    Path(stats_path).write_text(json.dumps({"apply_latency_s": s["apply_latency_s"], "tick_s": s["tick_s"],
                                            "ticks": s["ticks"], "missed": s["missed"], "arrivals": arrivals}))


def sink(address: str, stats_path: str, seconds: float) -> None:
    import zmq

    ctx = zmq.Context()
    sock = ctx.socket(zmq.ROUTER)
    sock.bind(address)
    print(sock.getsockopt_string(zmq.LAST_ENDPOINT), flush=True)
    arrivals = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if sock.poll(50):
            while True:
                try:
                    sock.recv_multipart(zmq.NOBLOCK)
                except zmq.Again:
                    break
                arrivals.append(time.monotonic())
    Path(stats_path).write_text(json.dumps({"arrivals": arrivals}))


def _spawn(args: list[str]) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE, text=True, cwd=str(ROOT))
    line = proc.stdout.readline().strip()
    if not line.startswith("tcp://"):
        proc.kill()
        raise RuntimeError(f"child did not start: {line!r}")
    return proc, line


# ------------------------------------------------------------------ measurements
def _config(folder: Path, address: str, images: str) -> Path:
    p = folder / f"robot_{images}.toml"
    p.write_text(f'urdf = "{ROOT}/urdf/mobile_manipulator.urdf"\ncalibration = "{ROOT}/configs/twin_calibration.toml"\n'
                 f'[transport]\nkind = "zmq"\naddress = "{address}"\ntimeout_s = 1.0\nimages = "{images}"\n')
    return p


def link_row(images: str, seconds: float, scenario: str) -> dict:
    from robot_hal.real_driver import RealRobotDriver

    tmp = Path(tempfile.mkdtemp())
    stats_path = tmp / "server.json"
    proc, address = _spawn(["--serve", "tcp://127.0.0.1:*", "--scenario", scenario, "--stats", str(stats_path),
                            "--seconds", str(seconds + 40)])
    driver = RealRobotDriver.from_config(_config(tmp, address, images))
    obs = driver.reset()
    q0 = obs.motor.copy()
    tr = driver.transport
    tr.stats["observe_rtt_s"].clear()
    cpu0, wall0 = _cpu_s(proc.pid), time.monotonic()
    steps = _drive_sine(driver, q0, seconds, observe=True)
    cpu, wall = _cpu_s(proc.pid) - cpu0, time.monotonic() - wall0
    driver.close()
    proc.terminate()
    proc.wait(timeout=60)
    srv = json.loads(stats_path.read_text())
    arr = np.diff(srv["arrivals"][-steps:])
    return {"row": f"servo on robot, images {images}", "observe_p50": _pct(tr.stats["observe_rtt_s"], 50),
            "observe_p99": _pct(tr.stats["observe_rtt_s"], 99), "cmd_p50": _pct(srv["apply_latency_s"][-steps:], 50),
            "cmd_p99": _pct(srv["apply_latency_s"][-steps:], 99), "jit_p50": _pct(np.abs(arr - PERIOD), 50),
            "jit_p99": _pct(np.abs(arr - PERIOD), 99), "setpoints_hz": 24 * len(srv["tick_s"][-steps:]) / wall, "cpu_pct": 100 * cpu / wall, "tick_p50": _pct(srv["tick_s"], 50),
            "obs_kib": float(np.median(tr.stats["obs_bytes"])) / 1024, "stale_obs": tr.stats["stale_obs"],
            "steps": steps}


class _SinkTransport:
    """servo on the policy computer: every setpoint goes over ZeroMQ; the joint state is the last setpoint."""

    servo_on_robot = False

    def __init__(self, address: str) -> None:
        import zmq

        from robot_hal.protocol import encode, pack_vec

        self._encode, self._pack = encode, pack_vec
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.DEALER)
        self.sock.linger = 0
        self.sock.connect(address)
        from robot_hal.urdf_spec import HOME_POSE

        self.pos = np.array(HOME_POSE)
        self.n = 0

    def connect(self):
        pass

    def read_joint_state(self):
        from robot_hal.transport import JointState

        return JointState(self.pos.copy(), np.zeros(13))

    def read_stereo_images(self):
        z = np.zeros((128, 256, 3), np.uint8)
        return z, z

    def send_setpoint(self, position, velocity, acceleration):
        self.n += 1
        self.sock.send(self._encode("target", self.n, x=self._pack(position), epoch=1, n=self.n))
        self.pos = position.copy()

    def stop(self):
        pass

    def close(self):
        self.sock.close(0)
        self.ctx.term()


def setpoint_row(seconds: float) -> dict:
    from robot_hal.real_driver import RealRobotDriver, Transport

    Transport.register(_SinkTransport)
    tmp = Path(tempfile.mkdtemp())
    stats_path = tmp / "sink.json"
    proc, address = _spawn(["--sink", "tcp://127.0.0.1:*", "--stats", str(stats_path), "--seconds", str(seconds + 15)])
    cfg = tmp / "robot_stream.toml"  # stream_timeout_s large: measure the jitter, do not fault on it
    cfg.write_text(f'calibration = "{ROOT}/configs/twin_calibration.toml"\nstream_timeout_s = 1.0\n'
                   f'reset_timeout_s = 10.0\n[transport]\nkind = "tcp"\naddress = "{address}"\n')
    driver = RealRobotDriver.from_config(cfg, transport=_SinkTransport(address))
    obs = driver.reset()
    q0 = obs.motor.copy()
    t_start = time.monotonic()
    steps = _drive_sine(driver, q0, seconds, observe=False)
    stream = dict(driver.stream_stats)
    driver.close()
    proc.wait(timeout=seconds + 60)
    arrivals = np.array(json.loads(stats_path.read_text())["arrivals"])
    arrivals = arrivals[arrivals >= t_start]
    iv = np.diff(arrivals)
    tick = 1.0 / SERVO_HZ
    return {"row": "servo on policy computer, 240 Hz setpoints", "rate_hz": len(arrivals) / (arrivals[-1] - arrivals[0]),
            "jit_p50": _pct(np.abs(iv - tick), 50), "jit_p99": _pct(np.abs(iv - tick), 99),
            "late_share": float(np.mean(iv > 2 * tick)), "max_gap_ms": float(iv.max() * 1e3),
            "missed_ticks": stream["missed_ticks"], "max_late_ms": stream["max_late_s"] * 1e3}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="measured seconds per row (default 30)")
    ap.add_argument("--images", choices=("raw", "jpeg", "both"), default="both")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios/take_kettle/nominal.toml"))
    ap.add_argument("--no-setpoints", action="store_true", help="skip the 240 Hz setpoint-streaming row")
    ap.add_argument("--serve", help=argparse.SUPPRESS)
    ap.add_argument("--sink", help=argparse.SUPPRESS)
    ap.add_argument("--stats", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve:
        return serve(args.serve, args.scenario, args.stats, args.seconds)
    if args.sink:
        return sink(args.sink, args.stats, args.seconds)
    print(f"# bench_link {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load {os.getloadavg()[0]:.1f}, "
          f"{args.seconds:.0f} s per row at 10 Hz over tcp://127.0.0.1")
    for images in (("raw", "jpeg") if args.images == "both" else (args.images,)):
        r = link_row(images, args.seconds, args.scenario)
        print(f"{r['row']}: observe round trip {r['observe_p50']:.2f} / p99 {r['observe_p99']:.2f} ms "
              f"({r['obs_kib']:.0f} KiB images); command latency {r['cmd_p50']:.2f} / p99 {r['cmd_p99']:.2f} ms; "
              f"target arrival jitter {r['jit_p50']:.2f} / p99 {r['jit_p99']:.2f} ms; setpoints {r['setpoints_hz']:.0f}/s; "
              f"server CPU {r['cpu_pct']:.0f}% of a core (twin tick {r['tick_p50']:.1f} ms); stale obs "
              f"{r['stale_obs']}/{r['steps']}", flush=True)
    if not args.no_setpoints:
        r = setpoint_row(args.seconds)
        print(f"{r['row']}: {r['rate_hz']:.1f} setpoints/s arrived; arrival jitter {r['jit_p50']:.2f} / p99 "
              f"{r['jit_p99']:.2f} ms (tick 4.17 ms); {100 * r['late_share']:.1f}% of intervals > 2 ticks, longest "
              f"gap {r['max_gap_ms']:.1f} ms; driver missed ticks {r['missed_ticks']}, latest wake-up "
              f"{r['max_late_ms']:.1f} ms", flush=True)


if __name__ == "__main__":
    main()
