"""`ZmqTransport`: RealRobotDriver's link to a robot server (robot_hal.zmq_server) over ZeroMQ.

    # configs/real_robot.twin.toml: [transport] kind = "zmq", address = "tcp://127.0.0.1:5555"
    driver = RealRobotDriver.from_config("configs/real_robot.twin.toml")   # builds a ZmqTransport
    driver.transport.stats       # round trips, ack latencies, stale replies, timeouts

The robot runs safety + the jerk-limited servo (`servo_on_robot = True`): `send_target` sends one
target per control period and returns at once; `read_joint_state` is one `observe` round trip whose
reply also carries the stereo pair that `read_stereo_images` then returns. One DEALER socket
(ZMQ_IMMEDIATE: nothing is queued for a server that is not connected; linger 0).

Timeouts: `connect` and `reset_robot` wait up to reset_timeout_s (a server may be starting);
otherwise (transport.timeout_s) every request waits at most that long for the reply with its own
sequence number — replies to older requests (a slow server, reordering) are dropped and counted in
`stats["stale_replies"]`; a target not acknowledged within timeout_s makes the next `send_target`
fail. Each failure is a TransportError with one line naming the server, the request and the limit;
the driver turns it into a fault (HardwareFault) and holds. After a server restart, `reset` says
hello again and the link resumes (ZeroMQ reconnects by itself).

Security: an address off loopback needs `transport.server_key` (the server's public key file) and
`transport.client_key` (this client's secret key file); on loopback they are optional (CURVE is
used whenever they are given). See robot_hal.zmq_keys.
"""
from __future__ import annotations

import collections
import time
from typing import TYPE_CHECKING

import numpy as np

from robot_hal.protocol import VERSION, ProtocolError, decode, decode_images, encode, pack_vec, unpack_vec
from robot_hal.transport import JointState, Transport, TransportError
from robot_hal.zmq_keys import SecurityError, is_loopback, load_keypair

if TYPE_CHECKING:
    from robot_hal.real_config import RealRobotConfig

ACK_WINDOW = 64  # targets whose ack time is kept (latency figures)


class ZmqTransport(Transport):
    servo_on_robot = True

    def __init__(self, config: "RealRobotConfig", *, height: int = 128, width: int = 256, dof: int = 13) -> None:
        tc = config.transport
        self.address = tc.address
        self.timeout = float(tc.timeout_s)
        self.reset_timeout = float(config.reset_timeout_s)
        self.images, self.quality = tc.images, int(tc.jpeg_quality)
        self.height, self.width, self.dof = height, width, dof
        if (tc.server_key is None) != (tc.client_key is None):
            raise SecurityError(f"{config.source}: transport.server_key and transport.client_key go together; set both")
        if tc.server_key is None and not is_loopback(self.address):
            raise SecurityError(f"{config.source}: transport.address {self.address} is off loopback: set transport.server_key "
                                "and transport.client_key (CURVE key files; `msarnn make-keys DIR` makes them)")
        self._keys = None
        if tc.server_key is not None:
            server_public, _ = load_keypair(tc.server_key, "transport.server_key")
            public, secret = load_keypair(tc.client_key, "transport.client_key")
            if secret is None:
                raise SecurityError(f"{config.source}: transport.client_key {tc.client_key} holds no secret key "
                                    "(use the .key_secret file)")
            self._keys = (server_public, public, secret)
        self._ctx = None
        self._sock = None
        self._poller = None
        self._seq = 0
        self.epoch = 0
        self.session: str | None = None
        self.welcome: dict | None = None
        self.last_obs: dict | None = None
        self.twin: dict | None = None  # twin-only facts of the latest observation (None from a real robot)
        self.episode_hint: int | None = None  # twin-only: the scenario episode the next reset should serve
        # what the server must announce in its welcome's `twin` facts (e.g. task, scenario_fingerprint);
        # a mismatch is refused at hello, before the first command (None: no check, a real robot)
        self.expect: dict | None = None
        self._left = self._right = None
        self._n = self._last_target = 0  # targets sent since the last reset (the server counts the same)
        self._unacked: collections.OrderedDict[int, float] = collections.OrderedDict()
        self.stats: dict = {"observe_rtt_s": [], "ack_s": [], "stale_replies": 0, "timeouts": 0, "rejected": 0,
                            "obs_bytes": [], "targets": 0, "stale_obs": 0, "last_error": None}

    # ------------------------------------------------------------------ Transport
    def connect(self) -> None:
        import zmq

        if self._sock is None:
            self._ctx = zmq.Context()
            s = self._ctx.socket(zmq.DEALER)
            s.linger = 0
            s.setsockopt(zmq.IMMEDIATE, 1)
            s.setsockopt(zmq.SNDHWM, 100)
            s.setsockopt(zmq.RCVHWM, 100)
            s.setsockopt(zmq.RECONNECT_IVL, 100)
            s.setsockopt(zmq.RECONNECT_IVL_MAX, 200)
            if self._keys is not None:
                s.curve_serverkey, s.curve_publickey, s.curve_secretkey = self._keys
            s.connect(self.address)
            self._sock = s
            self._poller = zmq.Poller()
            self._poller.register(s, zmq.POLLIN)
        self._hello()

    def _hello(self) -> None:
        # blocking like connect/reset: wait up to reset_timeout_s for a server that is (re)starting
        w = self._request("hello", self.reset_timeout, client="robot_hal.ZmqTransport")
        if w["dof"] != self.dof:
            raise TransportError(f"robot server at {self.address} has {w['dof']} DoF; this driver expects {self.dof}")
        if w["protocol"] != VERSION:
            raise TransportError(f"robot server at {self.address} speaks protocol {w['protocol']}; this driver speaks {VERSION}")
        self._check_announced(w["twin"])
        self.welcome, self.session = w, w["session"]

    def _check_announced(self, twin: dict | None) -> None:
        """Refuse a server that serves something else than `expect` asks for (one line naming what differs)."""
        if not self.expect:
            return
        if twin is None:
            raise TransportError(f"robot server at {self.address} announces no task (a real robot or an older server), "
                                 f"but this client expects {self.expect}: run it against `msarnn serve-twin`")
        differ = [f"{k} {twin.get(k)!r} (expected {v!r})" for k, v in self.expect.items() if twin.get(k) != v]
        if differ:
            raise TransportError(f"robot server at {self.address} serves another scenario: {', '.join(differ)}; "
                                 f"start it with the same --scenario, or point the robot config at the right server")

    def reset_robot(self, home: np.ndarray | None) -> None:
        self._hello()  # a restarted server has a new session: say hello again
        msg = self._request("reset", self.reset_timeout, home=None if home is None else pack_vec(home),
                            episode=self.episode_hint, images=self.images, quality=self.quality)
        self.epoch = msg["epoch"]
        self._unacked.clear()
        self._n = self._last_target = 0
        self._take_obs(msg)

    def read_joint_state(self) -> JointState:
        t0 = time.monotonic()
        msg = self._request("observe", self.timeout, images=self.images, quality=self.quality)
        self.stats["observe_rtt_s"].append(time.monotonic() - t0)
        self._take_obs(msg)
        return JointState(unpack_vec(msg, "x", self.dof), unpack_vec(msg, "dx", self.dof), estop=bool(msg["estop"]))

    def read_stereo_images(self) -> tuple[np.ndarray, np.ndarray]:
        if self._left is None:
            raise TransportError("read_stereo_images before any observation")
        return self._left, self._right

    def send_target(self, target: np.ndarray) -> None:
        import zmq

        self._drain()
        if self._unacked:
            seq, t = next(iter(self._unacked.items()))
            if time.monotonic() - t > self.timeout:
                self.stats["timeouts"] += 1
                raise self._fail(f"robot server at {self.address} did not acknowledge target #{seq} within "
                                 f"timeout_s={self.timeout} s (server down or stalled)")
        self._seq += 1
        self._n += 1
        try:
            self._sock.send(encode("target", self._seq, x=pack_vec(target), epoch=self.epoch, n=self._n), zmq.NOBLOCK)
        except zmq.Again:
            raise self._fail(f"robot server at {self.address} is not connected (cannot send target)") from None
        self._unacked[self._seq] = time.monotonic()
        self._last_target = self._n
        while len(self._unacked) > ACK_WINDOW:
            self._unacked.popitem(last=False)
        self.stats["targets"] += 1

    def send_setpoint(self, position, velocity, acceleration) -> None:
        raise NotImplementedError("ZmqTransport sends control-rate targets; the robot server runs the servo "
                                  "(servo_on_robot = True, docs/hardware.md)")

    def privileged_target(self) -> np.ndarray:
        """Twin-only: the scripted expert's next target from a twin server (raw units). The server plans it
        (IK) while answering, which can take longer than a link round trip: waits up to reset_timeout_s."""
        return unpack_vec(self._request("privileged", self.reset_timeout), "x", self.dof)

    def stop(self) -> None:
        """Best effort, never blocks or raises: tell the server to hold now."""
        self._post("stop", reason="the client driver stopped (fault, emergency_stop or close)")

    def close(self) -> None:
        if self._sock is not None:
            self._post("bye")
            self._sock.close(0)
            self._ctx.term()
            self._sock = self._ctx = None

    # ------------------------------------------------------------------ internals
    def _post(self, kind: str, **fields) -> None:
        import zmq

        if self._sock is None:
            return
        self._seq += 1
        try:
            self._sock.send(encode(kind, self._seq, **fields), zmq.NOBLOCK)
        except zmq.ZMQError:
            pass

    def _fail(self, line: str) -> TransportError:
        self.stats["last_error"] = line
        return TransportError(line)

    def _request(self, kind: str, timeout: float, **fields) -> dict:
        import zmq

        if self._sock is None:
            raise self._fail(f"ZmqTransport.{kind} before connect()")
        self._seq += 1
        seq = self._seq
        try:
            self._sock.send(encode(kind, seq, **fields), zmq.NOBLOCK)
        except zmq.Again:
            # IMMEDIATE: no connection yet (server starting, restarting or gone): retry until the deadline
            deadline = time.monotonic() + timeout
            while True:
                time.sleep(0.01)
                try:
                    self._sock.send(encode(kind, seq, **fields), zmq.NOBLOCK)
                    break
                except zmq.Again:
                    if time.monotonic() > deadline:
                        self.stats["timeouts"] += 1
                        raise self._fail(f"no connection to a robot server at {self.address} within timeout_s={timeout} s "
                                         f"({kind}): is it running, and does it accept this client (a CURVE server "
                                         f"refuses clients without an authorized key)?") from None
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not self._poller.poll(left * 1e3):
                self.stats["timeouts"] += 1
                hint = " (or it refused this client's CURVE key)" if self._keys is not None else ""
                raise self._fail(f"robot server at {self.address} did not answer {kind} #{seq} within "
                                 f"timeout_s={timeout} s (down or stalled{hint})")
            msg = self._recv()
            if msg is None or msg["s"] != seq:
                continue
            if msg["k"] == "error":
                self.stats["rejected"] += 1
                raise self._fail(f"robot server at {self.address} rejected {kind}: {msg['reason']} ({msg['code']})")
            return msg

    def _recv(self) -> dict | None:
        """One reply; acks are booked here, replies to other requests are counted as stale."""
        import zmq

        try:
            frame = self._sock.recv(zmq.NOBLOCK)
        except zmq.Again:
            return None
        try:
            msg = decode(frame, "server")
        except ProtocolError:
            self.stats["stale_replies"] += 1
            return None
        if msg["k"] == "ack" or (msg["k"] == "error" and msg["s"] in self._unacked):
            t = self._unacked.pop(msg["s"], None)
            if t is not None:
                # the server's send time minus ours: valid where both share one monotonic clock (loopback)
                self.stats["ack_s"].append(float(msg["t"]) - t)
                if msg["k"] == "error":
                    self.stats["rejected"] += 1
                    self.stats["last_error"] = f"target #{msg['s']} rejected: {msg['reason']}"
            return None
        if msg["s"] != self._seq:
            self.stats["stale_replies"] += 1
        return msg

    def _drain(self) -> None:
        while self._poller.poll(0):
            msg = self._recv()
            if msg is not None and msg["s"] != self._seq:
                pass  # stale: counted in _recv

    def _take_obs(self, msg: dict) -> None:
        self.stats["obs_bytes"].append(sum(len(msg["img"][k]) for k in ("l", "r")) if msg["img"] else 0)
        if msg["img"] is not None:
            self._left, self._right = decode_images(msg["img"], self.height, self.width)
        if msg["applied"] < self._last_target:
            self.stats["stale_obs"] += 1  # the robot had not yet applied our latest target
        self.last_obs, self.twin = msg, msg["twin"]
