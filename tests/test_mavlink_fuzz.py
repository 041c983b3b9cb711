"""Hypothesis fuzzing of a running `huauv sitl`: 10,000 random, mutated and hostile MAVLink
datagrams at its UDP port.

Phase 1 (8,000 datagrams, vehicle disarmed at the spawn hold): random bytes, valid frames of
harmless meaning (addressed to us, or to others, or of types the SITL ignores) and mutations of
them (bit flips, byte swaps, truncation, extension, splices, header damage). After every batch
of 100 the vehicle's state is read back over MAVLink (HEARTBEAT, LOCAL_POSITION_NED, the
parameter hash) and must be exactly what it was, unless a datagram of the batch held a valid
frame other than the harmless ones we built (judged by pymavlink's own parser, independently of
the SITL's code); and the SITL's dropped-datagram counter must have grown by exactly the number of
datagrams without a valid frame.

Phase 2 (2,000 datagrams, armed and flying in GUIDED): valid frames with hostile values for
every message type the SITL acts on (NaN, inf, huge and subnormal floats, random masks, frames,
commands, out-of-bounds parameters). The process must survive, the parameters stay at their
defaults, the vehicle state stay finite, and every setpoint it reports actuating
(POSITION_TARGET_LOCAL_NED) must be finite and inside the guided limits.
"""

from __future__ import annotations

import math
import socket
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v10 import ardupilotmega as mav1
from pymavlink.dialects.v20 import ardupilotmega as mav2
from test_sitl import Sitl

from firmware_bridge.params import BridgeParams

BATCH = 100
PHASE1_EXAMPLES = 80
PHASE2_EXAMPLES = 20
SYSID = 1
HANDLED = {"COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED", "PARAM_REQUEST_LIST",
           "PARAM_REQUEST_READ", "PARAM_SET", "MISSION_REQUEST_LIST", "TIMESYNC"}


def _enc(v2: bool):
    m = mav2.MAVLink(None, srcSystem=200, srcComponent=1) if v2 else mav1.MAVLink(None, srcSystem=200,
                                                                                   srcComponent=1)
    return m


def harmless_frames() -> list[bytes]:
    """Valid frames that must change nothing: read-only requests, refusals, foreign targets."""
    out = []
    for v2 in (True, False):
        m = _enc(v2)
        msgs = [
            m.command_long_encode(SYSID, 1, 31000, 0, 1, 2, 3, 4, 5, 6, 7),  # unsupported command
            m.command_long_encode(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),  # arm, for system 2
            m.command_long_encode(SYSID, 1, 176, 0, 1, 5, 0, 0, 0, 0, 0),  # LOITER (already)
            m.command_long_encode(SYSID, 1, 176, 0, 1, 99, 0, 0, 0, 0, 0),  # unknown mode: denied
            m.command_long_encode(SYSID, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0),  # disarm (already)
            m.command_long_encode(SYSID, 1, 512, 0, 30, 0, 0, 0, 0, 0, 0),  # request ATTITUDE
            m.command_int_encode(SYSID, 1, 1, 31001, 0, 0, 0, 0, 0, 0, 0, 0, 0),
            m.set_mode_encode(SYSID, 1, 5),
            m.set_mode_encode(9, 1, 4),
            m.param_set_encode(SYSID, 1, b"NO_SUCH_PARAM", 1.0, 9),
            m.param_set_encode(SYSID, 1, b"CTL_A_TILT_MAX", 500.0, 9),  # out of bounds: refused
            m.param_set_encode(SYSID, 1, b"GUID_TIMEOUT", float("nan"), 9),
            m.param_request_read_encode(SYSID, 1, b"CTL_A_POS_P_X", -1),
            m.param_request_read_encode(SYSID, 1, b"", 9999),
            m.set_position_target_local_ned_encode(0, SYSID, 1, 1, 0x05C7, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0),
            m.heartbeat_encode(6, 8, 0, 0, 0, 3),
            m.timesync_encode(0, 12345),
            m.mission_request_list_encode(SYSID, 1),
        ]
        out += [bytes(x.pack(m)) for x in msgs]
    return out


HARMLESS = harmless_frames()
_IGNORED_IDS = sorted(i for i, c in mav2.mavlink_map.items() if c.msgname not in HANDLED)


def raw_v2_frame(msgid: int, payload: bytes, sysid: int = 200, seq: int = 0) -> bytes:
    """A correct MAVLink 2 frame with any payload (trailing zeros may be truncated, as the spec
    allows), for message types the SITL does not act on."""
    cls = mav2.mavlink_map[msgid]
    payload = payload[: cls.unpacker.size]
    hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq & 0xFF, sysid, 1, msgid & 0xFFFF, msgid >> 16)
    crc = mav2.x25crc(hdr[1:] + payload)
    crc.accumulate(struct.pack("B", cls.crc_extra))
    return hdr + payload + struct.pack("<H", crc.crc)


def classify(data: bytes) -> list:
    """pymavlink's own verdict on one datagram: the valid messages in it."""
    p = mav2.MAVLink(None)
    p.robust_parsing = True
    try:
        msgs = p.parse_buffer(data) or []
    except Exception:
        return []
    return [m for m in msgs if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN")]


@st.composite
def mutated(draw, base):
    b = bytearray(draw(base))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "byte", "truncate", "extend", "insert", "delete", "magic", "len"]))
        if op == "flip" and b:
            i = draw(st.integers(0, len(b) - 1))
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "byte" and b:
            b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
        elif op == "truncate" and b:
            b = b[: draw(st.integers(0, len(b) - 1))]
        elif op == "extend":
            b += draw(st.binary(min_size=1, max_size=40))
        elif op == "insert":
            i = draw(st.integers(0, len(b)))
            b[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete" and len(b) > 1:
            i = draw(st.integers(0, len(b) - 1))
            del b[i : i + draw(st.integers(1, 8))]
        elif op == "magic" and b:
            b[0] = draw(st.sampled_from([0xFD, 0xFE, 0x00, 0x55, 0xFF]))
        elif op == "len" and len(b) > 1:
            b[1] = draw(st.integers(0, 255))
    return bytes(b)


harmless = st.sampled_from(HARMLESS)
ignored_valid = st.builds(raw_v2_frame, st.sampled_from(_IGNORED_IDS), st.binary(max_size=255),
                          st.integers(1, 255), st.integers(0, 255))
garbage = st.binary(min_size=0, max_size=300)
with_magic = st.builds(lambda a, b: bytes([a]) + b, st.sampled_from([0xFD, 0xFE]), st.binary(max_size=280))
datagram = st.one_of(garbage, with_magic, harmless, ignored_valid, mutated(harmless), mutated(ignored_valid),
                     st.builds(lambda a, b: a + b, st.one_of(harmless, ignored_valid), garbage),
                     st.builds(lambda a, b: a + b, garbage, mutated(harmless)))


class Snapshot:
    def __init__(self, sitl: Sitl):
        v = sitl.v
        for mid, name in ((0, "HEARTBEAT"), (32, "LOCAL_POSITION_NED"), (1, "SYS_STATUS")):
            v.last.pop(name, None)
            if name == "HEARTBEAT":
                v.heartbeat = None
            assert v.request_message(mid) == 0
            v.wait_for(lambda n=name: (v.heartbeat if n == "HEARTBEAT" else v.last.get(n)) is not None, 5.0, name)
        hb, lp, ss = v.heartbeat, v.last["LOCAL_POSITION_NED"], v.last["SYS_STATUS"]
        self.vehicle = (hb.base_mode, hb.custom_mode, hb.system_status, lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz,
                        v.param_get("_HASH_CHECK"))
        self.dropped = ss.errors_comm
        self.handler_errors = ss.errors_count3


@pytest.fixture(scope="module")
def target():
    s = Sitl(speedup="4")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    state = {"sitl": s, "sock": sock, "sent": 0, "valid_unexpected": 0, "batches_checked": 0}
    yield state
    sock.close()
    err = s.close()
    assert s.proc.returncode == 0, err[-2000:]
    assert "Traceback" not in err


def _send(state, frames) -> None:
    for f in frames:
        state["sock"].sendto(f, ("127.0.0.1", state["sitl"].port))
    state["sent"] += len(frames)


@settings(max_examples=PHASE1_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck), phases=(Phase.explicit, Phase.generate))
@given(batch=st.lists(datagram, min_size=BATCH, max_size=BATCH))
def _phase1(target, batch):
    sitl = target["sitl"]
    before = target.get("snap") or Snapshot(sitl)
    invalid = 0
    unexpected = False
    for d in batch:
        msgs = classify(d)
        if not msgs:
            invalid += 1
        for m in msgs:
            raw = bytes(m.get_msgbuf())
            if raw not in HARMLESS and m.get_type() in HANDLED:
                unexpected = True
    _send(target, batch)
    after = Snapshot(sitl)
    assert after.handler_errors == 0
    assert after.dropped == before.dropped + invalid  # every datagram without a valid frame dropped, counted
    if unexpected:
        target["valid_unexpected"] += 1
    else:
        assert after.vehicle == before.vehicle  # nothing changed: pose, arming, mode, parameters
        target["batches_checked"] += 1
    target["snap"] = after


def test_phase1_random_and_mutated_frames_change_nothing(target):
    sitl = target["sitl"]
    s0 = Snapshot(sitl)
    assert s0.vehicle[0] & 128 == 0 and s0.vehicle[1] == 5  # disarmed, LOITER, at the spawn hold
    target["snap"] = s0
    _phase1(target)
    assert target["sent"] == PHASE1_EXAMPLES * BATCH
    assert target["batches_checked"] >= PHASE1_EXAMPLES - 2
    assert sitl.proc.poll() is None


finite_or_not = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                          st.sampled_from([0.0, -0.0, 1e38, -1e38, 1e-45, 3.0, 0.25, -1.0, 2.0**31]))
u8, u16, i32 = st.integers(0, 255), st.integers(0, 65535), st.integers(-(2**31), 2**31 - 1)
_PARAM_NAMES = [b"CTL_A_POS_P_X", b"CTL_A_TILT_MAX", b"CTL_W_VEL_TAU", b"CTL_MED_EXIT", b"GUID_TIMEOUT",
                b"GUID_SPD_XY", b"_HASH_CHECK", b"CTL_A_POS_P_X\xff\x00", b"\xff" * 16]
# values a PARAM_SET may carry that must always be refused
bad_param_value = st.one_of(st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e38, -1e38, -1.0, 1e6]))


@st.composite
def hostile(draw):
    m = _enc(draw(st.booleans()))
    kind = draw(st.sampled_from(["sp", "sp", "sp", "cmd", "cmd_int", "mode", "param", "interval", "misc"]))
    tgt = draw(st.sampled_from([SYSID, 0]))
    if kind == "sp":
        mask = draw(st.one_of(st.integers(0, 0xFFFF), st.sampled_from([0x05C7, 0x09C7, 0x0DC7, 0x0DF8, 0x0FC7])))
        frame = draw(st.one_of(st.sampled_from([1, 7, 8, 9, 12]), u8))
        vals = [draw(finite_or_not) for _ in range(11)]
        msg = m.set_position_target_local_ned_encode(draw(st.integers(0, 2**32 - 1)), tgt, 1, frame, mask, *vals)
    elif kind in ("cmd", "cmd_int"):
        cmd = draw(st.sampled_from([176, 400, 510, 511, 512, 520, 115, 31000, 0, 65535]))
        ps = [draw(finite_or_not) for _ in range(7)]
        if cmd == 400:  # never the forced disarm (the test needs the vehicle in the air)
            ps[1] = 0.0 if ps[1] == 21196.0 else ps[1]
        if kind == "cmd":
            msg = m.command_long_encode(tgt, 1, cmd, draw(u8), *ps)
        else:
            msg = m.command_int_encode(tgt, 1, draw(u8), cmd, 0, 0, *ps[:4], draw(i32), draw(i32), ps[6])
    elif kind == "mode":
        msg = m.set_mode_encode(tgt, draw(u8), draw(st.integers(0, 2**32 - 1)))
    elif kind == "param":
        msg = m.param_set_encode(tgt, 1, draw(st.sampled_from(_PARAM_NAMES)), draw(bad_param_value), draw(u8))
    elif kind == "interval":
        msg = m.command_long_encode(tgt, 1, 511, 0, draw(st.one_of(st.sampled_from([0, 30, 32, 105, 330]),
                                                                     finite_or_not)),
                                    draw(finite_or_not), 0, 0, 0, 0, 0)
    else:
        msg = draw(st.sampled_from([m.param_request_list_encode(tgt, 1), m.mission_request_list_encode(tgt, 1),
                                    m.timesync_encode(0, draw(st.integers(-(2**63), 2**63 - 1))),
                                    m.param_request_read_encode(tgt, 1, b"\xfe" * 16, draw(st.integers(-32768,
                                                                                                       32767)))]))
    return bytes(msg.pack(m))


@settings(max_examples=PHASE2_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck), phases=(Phase.explicit, Phase.generate))
@given(batch=st.lists(hostile(), min_size=BATCH, max_size=BATCH))
def _phase2(target, batch):
    assert all(classify(d) for d in batch)  # all valid frames
    _send(target, batch)
    s = Snapshot(target["sitl"])
    assert s.handler_errors == 0
    lp = target["sitl"].v.last["LOCAL_POSITION_NED"]
    assert all(math.isfinite(x) for x in (lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz))


def test_phase2_hostile_valid_frames_while_flying(target):
    sitl = target["sitl"]
    v = sitl.v
    h0 = v.param_get("_HASH_CHECK")
    assert v.set_mode("GUIDED") == 0 and v.arm() == 0
    targets = []
    v.on_message = lambda m: (sitl._record(m), targets.append(m) if m.get_type() == "POSITION_TARGET_LOCAL_NED"
                              else None)
    sent0 = target["sent"]
    _phase2(target)
    assert target["sent"] - sent0 == PHASE2_EXAMPLES * BATCH
    assert target["sent"] == 10_000
    assert sitl.proc.poll() is None
    assert v.param_get("_HASH_CHECK") == h0  # every hostile PARAM_SET refused
    arr = np.array(sitl.pos)
    assert len(arr) > 100 and np.isfinite(arr).all()
    assert targets, "no actuated setpoint reported"
    for t in targets:
        vals = (t.vx, t.vy, t.vz, t.yaw, t.yaw_rate)
        assert all(math.isfinite(x) for x in vals)
        assert math.hypot(t.vx, t.vy) <= 1.0 + 1e-5 and abs(t.vz) <= 0.5 + 1e-5
        assert abs(t.yaw_rate) <= BridgeParams().max_yaw_rate_radps + 1e-5
