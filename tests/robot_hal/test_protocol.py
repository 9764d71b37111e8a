"""robot_hal.protocol: messages round-trip; every bad frame is a ProtocolError with a code, never another error."""
from __future__ import annotations

import msgpack
import numpy as np
import pytest

from robot_hal.protocol import (
    MAX_FRAME_BYTES,
    VERSION,
    ProtocolError,
    decode,
    decode_images,
    encode,
    encode_images,
    pack_vec,
    unpack_vec,
)


def _stereo(seed: int = 0):
    rng = np.random.default_rng(seed)
    left = np.zeros((128, 256, 3), np.uint8)
    left[..., 0] = np.arange(256, dtype=np.uint8)[None, :]
    left[40:80, 100:160] = (200, 30, 90)
    right = np.roll(left, -6, axis=1).copy()
    return left, np.clip(right.astype(int) + rng.integers(-2, 3, right.shape), 0, 255).astype(np.uint8)


def test_target_round_trip_is_exact():
    x = np.linspace(-1.3, 2.7, 13)
    msg = decode(encode("target", 5, x=pack_vec(x), epoch=2, n=9))
    assert (msg["k"], msg["s"], msg["epoch"], msg["n"], msg["v"]) == ("target", 5, 2, 9, VERSION)
    assert np.array_equal(unpack_vec(msg, "x"), x)


def test_raw_images_round_trip_exactly_and_jpeg_closely():
    left, right = _stereo()
    for enc in ("raw", "jpeg"):
        img = encode_images(left, right, enc=enc, quality=90)
        frame = encode("obs", 1, x=pack_vec(np.zeros(13)), dx=pack_vec(np.zeros(13)), estop=False, stamp=0.5, img=img,
                       applied=0, epoch=1, holding=True, twin=None)
        l2, r2 = decode_images(decode(frame, "server")["img"], 128, 256)
        assert l2.shape == (128, 256, 3) and l2.dtype == np.uint8
        if enc == "raw":
            assert np.array_equal(l2, left) and np.array_equal(r2, right)
            assert len(frame) > 2 * left.nbytes
        else:
            assert np.abs(l2.astype(int) - left).mean() < 4.0  # lossy but close
            assert len(frame) < left.nbytes  # both eyes in less than one raw eye


@pytest.mark.parametrize("frame, code", [
    (b"\xc1\xc1 not msgpack", "malformed"),
    (msgpack.packb([1, 2, 3]), "malformed"),
    (msgpack.packb({"v": 99, "k": "observe", "s": 1, "t": 0.0, "images": "raw", "quality": 90}), "version"),
    (msgpack.packb({"v": VERSION, "k": "teleport", "s": 1, "t": 0.0}), "kind"),
    (msgpack.packb({"v": VERSION, "k": "target", "s": 1, "t": 0.0, "x": b"", "epoch": 1}), "field"),
    (msgpack.packb({"v": VERSION, "k": "target", "s": "one", "t": 0.0, "x": b"", "epoch": 1, "n": 1}), "field"),
    (msgpack.packb({"v": VERSION, "k": "observe", "s": 1, "t": 0.0, "images": 3, "quality": 90}), "field"),
    (b"\x00" * (MAX_FRAME_BYTES + 1), "oversized"),
])
def test_bad_frames_are_protocol_errors_with_a_code(frame, code):
    with pytest.raises(ProtocolError) as e:
        decode(frame, "client")
    assert e.value.code == code and "\n" not in str(e.value)


def test_wrong_vector_length_and_wrong_direction_are_rejected():
    msg = decode(encode("target", 1, x=pack_vec(np.zeros(12)), epoch=1, n=1))
    with pytest.raises(ProtocolError, match="13 float64"):
        unpack_vec(msg, "x")
    with pytest.raises(ProtocolError, match="kind 'welcome' unknown"):
        decode(encode("welcome", 1, session="s", dof=13, period=0.1, names=[], twin=None), "client")


def test_image_size_mismatch_is_rejected():
    left, right = _stereo()
    img = encode_images(left[:64], right[:64])
    with pytest.raises(ProtocolError, match="64x256"):
        decode_images(img, 128, 256)
