"""The robot side of the link: serve any `RobotInterface` over ZeroMQ (robot_hal.protocol), with its own watchdog.

    server = RobotServer(backend, bind="tcp://127.0.0.1:5555")     # loopback: no keys needed
    server = RobotServer(backend, bind="tcp://0.0.0.0:5555", keys="keys/")   # elsewhere: CURVE required
    server.serve()                  # until server.shutdown() (or start() for a background thread)

The backend runs safety + the jerk-limited servo itself (PyBulletRobot and FakeRobot do; a vendor SDK
wrapped as a RobotInterface does too), so the policy computer sends one target per control period
and nothing at servo rate (docs/hardware.md says why). Time runs by itself: the server calls
`backend.command` once per control period on the monotonic clock, on a grid t_k = t_0 + k·period
(re-anchored, never bursting, when it falls behind):
  * a fresh target is applied as soon as it arrives, from t_k - period/2 on (so the robot reacts
    within the transport latency, and never runs more than half a period ahead of the wall clock);
  * without one, at t_k + period/2 the backend gets `command(None)` (no new target; counted "missed").
After each command the server reads `backend.observe()` once and answers every `observe` from that
cache (images encoded once per encoding).

Watchdog (whatever the client does): no fresh target for two control periods -> hold: the server
calls `backend.hold()` where the backend has one (the twin's servo brakes to rest at once) and keeps
sending `command(None)`, whose servo watchdog brakes as well. A client's `stop`, or `engage_estop()`
(the hardware button; SIGUSR1 in `msarnn serve-twin`), holds the same way and rejects targets until
`reset` (after `release_estop()` for the button). The last client that sent `reset` controls the
robot; targets from any other client are rejected ("foreign"). Five seconds without a message from
the controller: the robot holds; three seconds after a hold without a controller (the brake is done)
the server stops commanding the backend until the next reset.

Every rejected frame (oversized, malformed, wrong version, unknown kind, bad field, stale epoch or
sequence, foreign client, e-stop) is answered with an `error` naming why, counted in
`stats["rejected"][code]`, and the server keeps serving. Optional backend hooks: `hold()`,
`twin_state() -> dict` (twin-only facts sent with every observation), `privileged_target()` (a
twin-only expert), `select_episode(i)`.
"""
from __future__ import annotations

import collections
import secrets
import threading
from pathlib import Path
from typing import Callable

import numpy as np

from robot_hal.clock import SYSTEM_CLOCK, Clock
from robot_hal.interface import RobotInterface
from robot_hal.protocol import MAX_FRAME_BYTES, VERSION, ProtocolError, decode, encode, encode_images, pack_vec, unpack_vec
from robot_hal.zmq_keys import SecurityError, is_loopback, load_keypair

DEFAULT_BIND = "tcp://127.0.0.1:5555"
IDLE_AFTER_S = 5.0  # no message from the controlling client for this long -> hold and stop commanding
BRAKE_S = 3.0  # after a hold the backend is still commanded (command(None)) this long: the brake completes
POLL_MAX_S = 0.01  # the loop wakes at least this often (watchdog resolution)


class RobotServer:
    """Serves one RobotInterface; see the module docstring for timing, watchdog and rejections."""

    def __init__(self, backend: RobotInterface, bind: str = DEFAULT_BIND, *, keys: str | Path | None = None,
                 log: Callable[[str], None] | None = None, max_frame_bytes: int = MAX_FRAME_BYTES,
                 clock: Clock = SYSTEM_CLOCK) -> None:
        """`clock` (robot_hal.clock): the time the tick grid and the watchdog read (tests pass a manual one)."""
        import zmq

        self.clock = clock
        self.backend = backend
        self.period = float(backend.control_period)
        self.dof = len(backend.spec.joints)
        self.bind = bind
        self.max_frame_bytes = int(max_frame_bytes)
        self.log = log or (lambda line: None)
        if keys is None and not is_loopback(bind):
            raise SecurityError(f"refusing to serve on {bind} without authentication: off loopback a key folder is "
                                f"required (--keys DIR; make one with `msarnn make-keys DIR`)")
        self._ctx = zmq.Context()
        self._auth = None
        sock = self._ctx.socket(zmq.ROUTER)
        sock.linger = 0
        sock.setsockopt(zmq.MAXMSGSIZE, 16 * self.max_frame_bytes)  # a peer sending more is disconnected
        if keys is not None:
            from zmq.auth.thread import ThreadAuthenticator

            keys = Path(keys)
            public, secret = load_keypair(keys / "server.key_secret", "server secret key")
            if secret is None:
                raise SecurityError(f"{keys / 'server.key_secret'} holds no secret key")
            if not (keys / "authorized").is_dir():
                raise SecurityError(f"{keys / 'authorized'} (the client public keys to accept) does not exist")
            self._auth = ThreadAuthenticator(self._ctx)
            self._auth.start()
            self._auth.configure_curve(domain="*", location=str(keys / "authorized"))
            sock.curve_secretkey, sock.curve_publickey, sock.curve_server = secret, public, True
        try:
            sock.bind(bind)
        except zmq.ZMQError as e:
            self._close_sockets(sock)
            raise SecurityError(f"cannot bind {bind}: {e}") from None
        self._sock = sock
        self.address = sock.getsockopt_string(zmq.LAST_ENDPOINT)  # the bound address (tcp://127.0.0.1:* picks a port)
        self.secure = keys is not None
        self.session = secrets.token_hex(4)
        self.stats: dict = {"received": 0, "rejected": collections.Counter(), "targets": 0, "ticks": 0, "missed": 0,
                            "holds": 0, "observes": 0, "lost": 0, "apply_latency_s": [], "tick_s": []}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._estop_request: str | None = None
        self._estop_release = False
        # robot state (touched only by the serving thread)
        self.ready = False
        self.epoch = 0
        self.controller: bytes | None = None
        self.estop: str | None = None
        self.stopped: str | None = None
        self.holding = True
        self.hold_events: list[tuple[float, float]] = []  # (time of hold, seconds since the last fresh target)
        self.fault: str | None = None
        self._pending: np.ndarray | None = None
        self._pending_t = 0.0
        self._pending_seq = -1
        self._last_seq = -1
        self._applied_seq = -1
        self._last_fresh = 0.0
        self._last_msg = 0.0
        self._anchor = 0.0
        self._hold_t = -1e9
        self._ticks = 0
        self._obs: dict | None = None
        self._img_cache: dict = {}
        self._images = None

    # ------------------------------------------------------------------ running
    def serve(self, duration: float | None = None) -> None:
        """Serve until shutdown() (or for `duration` seconds)."""
        import zmq

        poller = zmq.Poller()
        poller.register(self._sock, zmq.POLLIN)
        end = None if duration is None else self.clock.monotonic() + duration
        try:
            while not self._stop.is_set() and (end is None or self.clock.monotonic() < end):
                now = self.clock.monotonic()
                wait = POLL_MAX_S
                if self.ready and self._commanding(now):
                    wait = min(wait, max(0.0, self._anchor + (self._ticks + 0.5) * self.period - now))
                if poller.poll(wait * 1e3):
                    while True:
                        try:
                            parts = self._sock.recv_multipart(zmq.NOBLOCK)
                        except zmq.Again:
                            break
                        self._handle(parts)
                self._housekeeping(self.clock.monotonic())
        finally:
            self._close()

    def start(self) -> threading.Thread:
        """serve() in a daemon thread (tests, notebooks); stop it with shutdown()."""
        self._thread = threading.Thread(target=self.serve, name="robot-server", daemon=True)
        self._thread.start()
        return self._thread

    def shutdown(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def engage_estop(self, reason: str = "hardware emergency stop engaged") -> None:
        """The robot's e-stop button (thread-safe): hold now, report estop, reject targets and resets."""
        self._estop_request = reason

    def release_estop(self) -> None:
        """Release the button (thread-safe); the client must still reset."""
        self._estop_release = True

    # ------------------------------------------------------------------ messages
    def _handle(self, parts: list[bytes]) -> None:
        self.stats["received"] += 1
        ident = parts[0]
        if len(parts) != 2:
            return self._reject(ident, -1, "malformed", f"expected one frame per message, got {len(parts) - 1}")
        try:
            msg = decode(parts[1], "client", self.max_frame_bytes)
        except ProtocolError as e:
            return self._reject(ident, -1, e.code, e.reason)
        now = self.clock.monotonic()
        kind, seq = msg["k"], msg["s"]
        if ident == self.controller:
            self._last_msg = now
        try:
            if kind == "hello":
                twin = self._call("twin_info")
                self._send(ident, "welcome", seq, session=self.session, dof=self.dof, period=self.period,
                           names=list(self.backend.spec.names), protocol=VERSION, twin=twin)
            elif kind == "reset":
                self._on_reset(ident, msg)
            elif kind == "observe":
                self._on_observe(ident, msg)
            elif kind == "target":
                self._on_target(ident, msg, now)
            elif kind == "privileged":
                target = self._call("privileged_target") if self.ready else None
                if target is None:
                    return self._reject(ident, seq, "unsupported", "this robot has no twin-only privileged policy"
                                        if self.ready else "privileged before reset")
                self._send(ident, "privileged", seq, x=pack_vec(target))
            elif kind == "heartbeat":
                self._send(ident, "heartbeat", seq)
            elif kind == "stop":
                if ident == self.controller or self.controller is None:
                    self.stopped = msg["reason"] or "stop requested by the client"
                    self._hold(now, f"client stop: {self.stopped}")
                self._send(ident, "ack", seq, ok=True, reason="")
            elif kind == "bye":
                if ident == self.controller:
                    self._hold(now, "client left")
                    self.controller = None
        except ProtocolError as e:
            self._reject(ident, seq, e.code, e.reason)

    def _on_reset(self, ident: bytes, msg: dict) -> None:
        seq = msg["s"]
        if self.estop is not None:
            return self._reject(ident, seq, "estop", f"{self.estop}: release the e-stop, then reset")
        home = None if msg["home"] is None else unpack_vec(msg, "home", self.dof)
        if msg["episode"] is not None and hasattr(self.backend, "select_episode"):
            self.backend.select_episode(int(msg["episode"]))
        try:
            self.backend.reset(home)
        except (ValueError, RuntimeError) as e:
            self.ready = False
            return self._reject(ident, seq, "reset", f"reset failed: {type(e).__name__}: {e}")
        now = self.clock.monotonic()
        self.ready, self.fault, self.stopped, self.holding = True, None, None, True
        self.epoch += 1
        self.controller = ident
        self._pending, self._last_seq, self._applied_seq = None, 0, 0
        self._anchor, self._ticks = now, 0
        self._last_fresh = self._last_msg = now
        self._refresh_obs()
        twin = self._obs.get("twin") or {}
        self.log(f"reset epoch {self.epoch}" + (f" (twin-only: episode {twin['episode']})" if "episode" in twin else ""))
        self._send_obs(ident, msg)

    def _on_observe(self, ident: bytes, msg: dict) -> None:
        if self._obs is None:
            return self._reject(ident, msg["s"], "not_ready", "observe before the first reset")
        self.stats["observes"] += 1
        self._send_obs(ident, msg)

    def _on_target(self, ident: bytes, msg: dict, now: float) -> None:
        seq = msg["s"]
        x = unpack_vec(msg, "x", self.dof)
        if not self.ready:
            return self._reject(ident, seq, "not_ready", "target before reset")
        if ident != self.controller:
            return self._reject(ident, seq, "foreign", "another client controls this robot (send reset to take over)")
        if msg["epoch"] != self.epoch:
            return self._reject(ident, seq, "stale", f"target of epoch {msg['epoch']}, robot is in epoch {self.epoch} (reset since)")
        n = msg["n"]
        if n <= self._last_seq:
            return self._reject(ident, seq, "stale", f"target #{n} is not newer than #{self._last_seq} (reordered)")
        for reason, code in ((self.estop, "estop"), (self.stopped, "stopped"), (self.fault, "fault")):
            if reason is not None:
                return self._reject(ident, seq, code, f"robot is holding ({reason}); send reset")
        if n > self._last_seq + 1:
            self.stats["lost"] += n - self._last_seq - 1  # targets that never arrived (dropped)
        self._last_seq = n
        self._pending, self._pending_t = x, float(msg["t"])
        self._pending_seq = n
        self._last_fresh = now
        self.stats["targets"] += 1
        if now >= self._anchor + (self._ticks - 0.5) * self.period:
            self._tick(now)
        self._send(ident, "ack", seq, ok=True, reason="")

    # ------------------------------------------------------------------ time and watchdog
    def _commanding(self, now: float) -> bool:
        """Keep the time running while a client controls the robot, and for BRAKE_S after any hold."""
        active = self.controller is not None and now - self._last_msg < IDLE_AFTER_S
        return active or not self.holding or now - self._hold_t < BRAKE_S

    def _housekeeping(self, now: float) -> None:
        if self._estop_request is not None:
            self.estop, self._estop_request = self._estop_request, None
            self._hold(now, self.estop)
        if self._estop_release:
            self._estop_release, self.estop = False, None
            self.log("e-stop released")
        if not self.ready:
            return
        if not self.holding and now - self._last_fresh >= 2 * self.period:
            self._hold(now, f"no fresh target for {now - self._last_fresh:.3f} s (watchdog: 2 control periods)")
        if self.controller is not None and now - self._last_msg >= IDLE_AFTER_S:
            self._hold(now, "controller silent")
            self.log(f"controlling client silent for {IDLE_AFTER_S:.0f} s: holding, no longer commanding")
            self.controller = None
        if self._commanding(now) and now >= self._anchor + (self._ticks + 0.5) * self.period:
            self._tick(now)

    def _hold(self, now: float, why: str) -> None:
        self._pending = None
        if not self.ready:
            return
        if not self.holding:
            self.stats["holds"] += 1
            self.hold_events.append((now, now - self._last_fresh))
            self.log(f"hold: {why}")
        self.holding = True
        self._hold_t = now
        self._call("hold")

    def _tick(self, now: float) -> None:
        if now > self._anchor + (self._ticks + 2) * self.period:  # fell behind: re-anchor, never burst
            self._anchor = now - self._ticks * self.period
        target, self._pending = self._pending, None
        t0 = self.clock.monotonic()
        if target is None:
            self.stats["missed"] += 1
        else:
            self.holding = False
            self.stats["apply_latency_s"].append(t0 - self._pending_t)
            self._applied_seq = self._pending_seq
        try:
            self.backend.command(target)
        except Exception as e:  # the backend refused to move: hold and report, keep serving
            self.fault = f"backend.command failed: {type(e).__name__}: {e}"
            self.log(self.fault)
            self._hold(now, self.fault)
        self._ticks += 1
        self.stats["ticks"] += 1
        self._refresh_obs()
        self.stats["tick_s"].append(self.clock.monotonic() - t0)

    # ------------------------------------------------------------------ observations and replies
    def _refresh_obs(self) -> None:
        obs = self.backend.observe()
        self._images = (obs.left, obs.right)
        self._img_cache = {}
        self._obs = {"x": pack_vec(obs.motor), "dx": pack_vec(np.concatenate([obs.arm_velocity, obs.base_velocity])),
                     "stamp": float(obs.timestamp), "twin": self._call("twin_state")}

    def _send_obs(self, ident: bytes, msg: dict) -> None:
        key = (msg["images"], msg["quality"])
        if key not in self._img_cache:
            self._img_cache[key] = encode_images(*self._images, enc=msg["images"], quality=msg["quality"])
        self._send(ident, "obs", msg["s"], **self._obs, img=self._img_cache[key], estop=self.estop is not None,
                   applied=self._applied_seq, epoch=self.epoch, holding=self.holding)

    def _call(self, hook: str):
        fn = getattr(self.backend, hook, None)
        return fn() if fn is not None else None

    def _send(self, ident: bytes, kind: str, seq: int, **fields) -> None:
        import zmq

        try:
            self._sock.send_multipart([ident, encode(kind, seq, **fields)], zmq.NOBLOCK)
        except zmq.ZMQError:  # the peer is gone or not reading: drop the reply
            pass

    def _reject(self, ident: bytes, seq: int, code: str, reason: str) -> None:
        self.stats["rejected"][code] += 1
        n = self.stats["rejected"][code]
        if n <= 3 or n % 100 == 0:
            self.log(f"rejected ({code}, #{n}): {reason}")
        self._send(ident, "error", seq, code=code, reason=reason)

    def _close(self) -> None:
        self._close_sockets(self._sock)

    def _close_sockets(self, sock) -> None:
        sock.close(0)
        if self._auth is not None:
            self._auth.stop()
        self._ctx.term()

    def summary(self) -> str:
        """One line of counters (for logs and the end of `msarnn serve-twin`)."""
        s = self.stats
        rej = ", ".join(f"{k} {v}" for k, v in sorted(s["rejected"].items())) or "none"
        return (f"{s['received']} messages, {s['targets']} targets, {s['ticks']} control periods "
                f"({s['missed']} without a fresh target), {s['lost']} targets lost, {s['holds']} holds; rejected: {rej}")
