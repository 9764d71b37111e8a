"""The robot link's wire format: one msgpack map per ZeroMQ frame, versioned, every field checked.

    frame = encode("target", seq=7, x=pack_vec(target), epoch=2)     # -> bytes
    msg = decode(frame)            # -> dict, or raises ProtocolError(code, reason) — never anything else
    x = unpack_vec(msg, "x")       # (D,) float64, D = 13

Every message is a map with
    v  protocol version (VERSION; anything else is rejected with code "version")
    k  kind, one of CLIENT_KINDS (policy computer -> robot) or SERVER_KINDS (robot -> policy computer)
    s  sequence number: the sender's counter; a reply carries the request's s
    t  the sender's monotonic clock [s] when it was sent (latency figures; clocks differ across hosts)
plus the fields of its kind (FIELDS). Vectors travel as raw little-endian float64 bytes (D × 8 bytes).

Kinds, client -> server:
    hello {client}                   -> welcome {session, dof, period, names, protocol, twin}
                                        protocol: VERSION; twin (twin-only): what the server serves —
                                        task, scenario, scenario_fingerprint — checked by the client
                                        (ZmqTransport.expect) before its first command
    reset {home: vec|nil, episode: int|nil, images, quality} -> obs (the robot is at home, holding)
    observe {images, quality}        -> obs {x, dx, estop, stamp, img, applied, epoch, holding, twin}
    target {x, epoch, n}             -> ack {ok, reason}   the next control-rate target, raw units;
                                                            n counts targets (gaps = lost, older = stale)
    privileged {}                    -> privileged {x}     twin-only: the scripted expert's target
    heartbeat {}                     -> heartbeat {}        liveness only; not a fresh command
    stop {reason}                    -> ack                 hold now (software e-stop) until the next reset
    bye {}                           (no reply)             the client leaves; the robot holds
Server -> client also: error {code, reason} in reply to anything it rejects.

Images (`img`): {enc: "raw"|"jpeg", h, w, l: bytes, r: bytes}; raw is H·W·3 uint8 RGB row-major,
jpeg one JFIF per eye (OpenCV). Frames larger than MAX_FRAME_BYTES are rejected unread ("oversized").
`twin` fields are twin-only facts (episode, task stages, TCP position): a real robot leaves them out.
"""
from __future__ import annotations

import time
from typing import Any

import msgpack
import numpy as np

VERSION = 1
MAX_FRAME_BYTES = 1 << 20  # 1 MiB: a raw stereo pair at 128×256 is 192 KiB
CLIENT_KINDS = ("hello", "reset", "observe", "target", "privileged", "heartbeat", "stop", "bye")
SERVER_KINDS = ("welcome", "obs", "ack", "privileged", "heartbeat", "error")
IMAGE_ENCODINGS = ("raw", "jpeg")
_VEC = "vec"
#: required fields per kind and their type (nil allowed where the tuple holds type(None))
FIELDS: dict[str, dict[str, Any]] = {
    "hello": {"client": str},
    "reset": {"home": (bytes, type(None)), "episode": (int, type(None)), "images": str, "quality": int},
    "observe": {"images": str, "quality": int},
    "target": {"x": bytes, "epoch": int, "n": int},
    "privileged": {},
    "heartbeat": {},
    "stop": {"reason": str},
    "bye": {},
    "welcome": {"session": str, "dof": int, "period": float, "names": list, "protocol": int, "twin": (dict, type(None))},
    "obs": {"x": bytes, "dx": bytes, "estop": bool, "stamp": float, "img": (dict, type(None)), "applied": int,
            "epoch": int, "holding": bool, "twin": (dict, type(None))},
    "ack": {"ok": bool, "reason": str},
    "error": {"code": str, "reason": str},
}
FIELDS_BY_DIRECTION = {"client": CLIENT_KINDS, "server": SERVER_KINDS}


class ProtocolError(ValueError):
    """A frame that is not a valid message; `code` is one of oversized, malformed, version, kind, field."""

    def __init__(self, code: str, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


def encode(kind: str, seq: int, **fields: Any) -> bytes:
    """One message as bytes (see the module docstring for kinds and fields)."""
    return msgpack.packb({"v": VERSION, "k": kind, "s": int(seq), "t": time.monotonic(), **fields}, use_bin_type=True)


def decode(frame: bytes, direction: str = "client", max_bytes: int = MAX_FRAME_BYTES) -> dict:
    """Parse and check one frame sent by `direction` ("client" or "server"); raises ProtocolError."""
    if len(frame) > max_bytes:
        raise ProtocolError("oversized", f"frame of {len(frame)} bytes exceeds the limit of {max_bytes} bytes")
    try:
        msg = msgpack.unpackb(frame, raw=False, strict_map_key=True)
    except Exception as e:  # msgpack raises several types for garbage
        raise ProtocolError("malformed", f"frame is not msgpack: {type(e).__name__}: {e}") from None
    if not isinstance(msg, dict):
        raise ProtocolError("malformed", f"message must be a map, got {type(msg).__name__}")
    if msg.get("v") != VERSION:
        raise ProtocolError("version", f"protocol version {msg.get('v')!r} not supported; this side speaks version {VERSION}")
    kinds = FIELDS_BY_DIRECTION[direction]
    kind = msg.get("k")
    if kind not in kinds:
        raise ProtocolError("kind", f"message kind {kind!r} unknown; allowed: {', '.join(kinds)}")
    for key, types in (("s", int), ("t", (int, float))):
        if not isinstance(msg.get(key), types) or isinstance(msg.get(key), bool):
            raise ProtocolError("field", f"{kind}: field {key!r} must be a number, got {msg.get(key)!r}")
    for key, types in FIELDS[kind].items():
        if key not in msg:
            raise ProtocolError("field", f"{kind}: missing field {key!r}")
        value = msg[key]
        types_t = types if isinstance(types, tuple) else (types,)
        if types_t == (float,) and isinstance(value, int) and not isinstance(value, bool):
            msg[key] = value = float(value)
        if not isinstance(value, types_t) or (isinstance(value, bool) and bool not in types_t):
            names = "/".join("nil" if t is type(None) else t.__name__ for t in types_t)
            raise ProtocolError("field", f"{kind}: field {key!r} must be {names}, got {type(value).__name__}")
    return msg


def pack_vec(x: np.ndarray) -> bytes:
    return np.ascontiguousarray(x, dtype="<f8").tobytes()


def unpack_vec(msg: dict, key: str, dof: int = 13) -> np.ndarray:
    """Field `key` of `msg` as a (dof,) float64 vector; a wrong length is ProtocolError("field")."""
    b = msg[key]
    if len(b) != 8 * dof:
        raise ProtocolError("field", f"{msg['k']}: field {key!r} must hold {dof} float64 ({8 * dof} bytes), got {len(b)} bytes")
    return np.frombuffer(b, dtype="<f8").astype(np.float64)


def encode_images(left: np.ndarray, right: np.ndarray, enc: str = "raw", quality: int = 90) -> dict:
    """The `img` field for a stereo pair (H, W, 3) uint8 RGB."""
    if enc not in IMAGE_ENCODINGS:
        raise ProtocolError("field", f"image encoding {enc!r} unknown; allowed: {', '.join(IMAGE_ENCODINGS)}")
    h, w = left.shape[:2]
    if enc == "raw":
        return {"enc": "raw", "h": h, "w": w, "l": np.ascontiguousarray(left).tobytes(),
                "r": np.ascontiguousarray(right).tobytes()}
    import cv2

    params = [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)]
    out = {"enc": "jpeg", "h": h, "w": w}
    for key, img in (("l", left), ("r", right)):
        ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(img[:, :, ::-1]), params)  # OpenCV wants BGR
        if not ok:
            raise ProtocolError("field", "JPEG encoding failed")
        out[key] = buf.tobytes()
    return out


def decode_images(img: Any, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The `img` field back to (left, right) (H, W, 3) uint8; anything else is ProtocolError("field")."""
    if not isinstance(img, dict) or img.get("enc") not in IMAGE_ENCODINGS:
        raise ProtocolError("field", f"obs: field 'img' must be a map with enc in {IMAGE_ENCODINGS}")
    if (img.get("h"), img.get("w")) != (height, width):
        raise ProtocolError("field", f"obs: images are {img.get('h')}x{img.get('w')} (HxW), expected {height}x{width}")
    eyes = []
    for key in ("l", "r"):
        b = img.get(key)
        if not isinstance(b, bytes):
            raise ProtocolError("field", f"obs: image {key!r} missing")
        if img["enc"] == "raw":
            if len(b) != height * width * 3:
                raise ProtocolError("field", f"obs: raw image {key!r} has {len(b)} bytes, expected {height * width * 3}")
            eyes.append(np.frombuffer(b, np.uint8).reshape(height, width, 3).copy())
        else:
            import cv2

            bgr = cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR)
            if bgr is None or bgr.shape != (height, width, 3):
                raise ProtocolError("field", f"obs: JPEG image {key!r} does not decode to {height}x{width}x3")
            eyes.append(np.ascontiguousarray(bgr[:, :, ::-1]))
    return eyes[0], eyes[1]
