"""The link's fast paths against pymavlink, byte for byte and field for field:

- FramePacker / Link.send_fields (the SITL's periodic streams) writes exactly the frames that
  pymavlink's MAVLink.send writes for the same values, sequence numbers included, for every
  packer the SITL uses (random values, arrays included) and for the telemetry encoders' values;
- valid_messages' fast decoder gives exactly the messages (type, fields, buffers, CRC, header)
  and bad-segment counts of pymavlink's robust parser, for datagrams of valid frames of every
  message type and for damaged ones (which it hands to that parser).
"""

from __future__ import annotations

import socket
import struct

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as M

from firmware_bridge import telemetry
from firmware_bridge.link import _FAST, Link, valid_messages, valid_messages_robust
from firmware_bridge.sitl import streams


def test_send_fields_writes_pymavlinks_frames():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    port = rx.getsockname()[1]
    fast, ref = Link(f"udpout:127.0.0.1:{port}", 1, 1), Link(f"udpout:127.0.0.1:{port}", 1, 1)
    rng = np.random.default_rng(0)
    try:
        for k in range(600):
            t = float(rng.uniform(0.0, 5000.0))
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            w = rng.normal(size=3) * (0.0 if k % 5 == 0 else 1.0)  # all-zero payload tails too
            baro = telemetry.BaroReading(t, float(w[0]), 0.1)
            depth = telemetry.DepthReading(t, abs(float(w[1])), 0.005)
            for packer, fields, msg in (
                    (streams._P_ATTITUDE, telemetry.attitude_fields(t, q, w), telemetry.attitude(ref.mav, t, q, w)),
                    (streams._P_LOCAL_POSITION, telemetry.local_position_ned_fields(t, w, -w),
                     telemetry.local_position_ned(ref.mav, t, w, -w)),
                    (streams._P_HIGHRES_IMU, telemetry.highres_imu_fields(t, w, q[:3]),
                     telemetry.highres_imu(ref.mav, t, w, q[:3])),
                    (streams._P_PRESSURE, telemetry.scaled_pressure_baro_fields(baro),
                     telemetry.scaled_pressure_baro(ref.mav, baro)),
                    (streams._P_PRESSURE2, telemetry.scaled_pressure_depth_fields(depth),
                     telemetry.scaled_pressure_depth(ref.mav, depth))):
                fast.send_fields(packer, *fields)
                ref.send(msg)
                assert rx.recv(65535) == rx.recv(65535), packer.msg_cls.msgname
        assert fast.stats.sent == ref.stats.sent and fast.mav.seq == ref.mav.seq
    finally:
        fast.close()
        ref.close()
        rx.close()


_INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
               "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
               "int64_t": (-2**63, 2**63 - 1)}


def _random_value(ftype: str, rng, zeros: bool):
    if ftype in ("float", "double"):
        return 0.0 if zeros else float(np.float32(rng.normal() * 10.0 ** int(rng.integers(-3, 6))))
    lo, hi = _INT_RANGES[ftype]
    return 0 if zeros else int(rng.integers(lo, hi, dtype=np.uint64 if ftype == "uint64_t" else np.int64))


def _random_args(cls, rng, zeros: bool) -> list:
    out = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        n = cls.array_lengths[cls.ordered_fieldnames.index(name)]
        out.append([_random_value(ftype, rng, zeros) for _ in range(n)] if n else _random_value(ftype, rng, zeros))
    return out


def test_every_sitl_packer_writes_pymavlinks_frames():
    """Every FramePacker the SITL streams with, random field values (arrays included)."""
    packers = [v for k, v in vars(streams).items() if k.startswith("_P_")]
    assert len(packers) >= 10
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    port = rx.getsockname()[1]
    fast, ref = Link(f"udpout:127.0.0.1:{port}", 1, 1), Link(f"udpout:127.0.0.1:{port}", 1, 1)
    rng = np.random.default_rng(2)
    try:
        for k in range(300):
            for p in packers:
                args = _random_args(p.msg_cls, rng, zeros=k % 10 == 0)
                fast.send_fields(p, *args)
                ref.send(p.msg_cls(*args))
                assert rx.recv(65535) == rx.recv(65535), p.msg_cls.msgname
    finally:
        fast.close()
        ref.close()
        rx.close()


def _frame(cls, payload: bytes, seq: int, sysid: int = 7, compid: int = 3) -> bytes:
    body = payload.rstrip(b"\x00") or payload[:1]
    mid = cls.id
    head = struct.pack("<BBBBBBBHB", 253, len(body), 0, 0, seq, sysid, compid, mid & 0xFFFF, mid >> 16)
    crc = M.x25crc(head[1:] + body)
    crc.accumulate(bytes([cls.crc_extra]))
    return head + body + struct.pack("<H", crc.crc)


def _same(a, b) -> None:
    assert type(a) is type(b) and a.get_type() == b.get_type()
    for f in a.get_fieldnames():
        assert repr(getattr(a, f)) == repr(getattr(b, f)), (a.get_type(), f)  # NaN-safe
    assert a.get_msgbuf() == b.get_msgbuf() and a.get_payload() == b.get_payload() and a.get_crc() == b.get_crc()
    ha, hb = a.get_header(), b.get_header()
    assert vars(ha) == vars(hb)
    assert a.get_signed() == b.get_signed() and a.get_link_id() == b.get_link_id()


def test_fast_decoder_equals_pymavlinks_parser():
    rng = np.random.default_rng(1)
    types = list(M.mavlink_map.values())
    n_fast = 0
    for k in range(3000):
        frames = []
        for j in range(int(rng.integers(1, 8))):
            cls = types[int(rng.integers(len(types)))]
            size = cls.unpacker.size
            raw = bytearray(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
            if k % 3 == 0:  # a zero tail: the payload goes truncated on the wire
                cut = int(rng.integers(0, size))
                raw[cut:] = bytes(size - cut)
            frames.append(_frame(cls, bytes(raw), (k + j) % 256))
        data = bytearray(b"".join(frames))
        if k % 4 == 1:  # damage: a flipped bit, a cut, garbage, a MAVLink 1 marker
            what = k % 16
            i = int(rng.integers(len(data)))
            if what < 5:
                data[i] ^= 1 << int(rng.integers(8))
            elif what < 9:
                data = data[:i]
            elif what < 13:
                data += bytes(rng.integers(0, 256, 5, dtype=np.uint8).tobytes())
            else:
                data[0] = 0xFE
        good, bad = valid_messages(bytes(data), 255, 190)
        ref_good, ref_bad = valid_messages_robust(bytes(data), 255, 190)
        assert bad == ref_bad and len(good) == len(ref_good), k
        for a, b in zip(good, ref_good, strict=True):
            _same(a, b)
        n_fast += _FAST.decode(bytes(data)) is not None
    assert n_fast > 1500  # the fast path decoded the undamaged ones (the damaged: pymavlink)
