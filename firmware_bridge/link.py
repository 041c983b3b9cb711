"""A MAVLink 2 link on any transport pymavlink's mavutil opens by URL (udpin:, udpout:, tcp:,
tcpin:, serial device), with hardened parsing and an optional tlog.

Parsing: every UDP datagram is parsed on its own (a frame never spans datagrams), so garbage
in one datagram cannot corrupt the next; streams (TCP, serial) keep one parser buffer. A
datagram that holds no valid frame is dropped and counted in `stats.bad_datagrams`; every bad
segment (bad prefix, bad CRC, truncated frame, unknown message id) is counted in
`stats.bad_frames`. On a UDP server (udpin:) a peer becomes a telemetry destination only once
it has sent a valid frame, so a stray or hostile sender is never streamed to.

Sending is always MAVLink 2; MAVLink 1 frames are understood on receipt. Inside `with
link.batch():` the frames sent are packed into as few writes as fit (one UDP datagram of at most
BATCH_MAX_BYTES, as ArduPilot packs its telemetry): the SITL sends each tick's telemetry so,
and every MAVLink parser (pymavlink, MAVSDK, this link) reads several frames per datagram.
"""

from __future__ import annotations

import operator
import os
import select
import socket
import struct
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from firmware_bridge.clock import Clock, SystemClock

UDP_MAX = 65535


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that is free on host right now (for a SITL and its companion on loopback)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]

_RCVBUF = 4 * 1024 * 1024
_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_mcrf4xx = getattr(mavlink2, "mcrf4xx", None)  # fastcrc's X.25 CRC, where pymavlink has it


class FramePacker:
    """One message type packed straight from its field values: the MAVLink 2 frame that
    pymavlink's `MAVLink.send(mav.<name>_encode(*values))` writes unsigned, byte for byte (the
    payload in wire order, its trailing zero bytes cut but one, the X.25 CRC with the type's
    crc_extra), without building the message object. For the SITL's periodic streams
    (Link.send_fields). An array field takes a sequence (its first n items packed, as
    pymavlink's pack indexes them)."""

    def __init__(self, msg_cls):
        self.msg_cls = msg_cls
        self.msgid = int(msg_cls.id)
        self.struct = msg_cls.unpacker
        self.order = tuple(msg_cls.fieldnames.index(n) for n in msg_cls.ordered_fieldnames)
        # {argument index: items} of the array fields (a char array is one bytes item)
        self.arrays = {i: n for i, n in zip(self.order, msg_cls.lengths, strict=True)
                       if n > 1 and msg_cls.fieldtypes[i] != "char"}
        self.crc_extra = bytes([msg_cls.crc_extra])
        # without array fields: the wire order in one C call (values() as a tuple)
        self.get = operator.itemgetter(*self.order) if not self.arrays and len(self.order) > 1 else None

    def values(self, args) -> list:
        """The struct's values in wire order."""
        if not self.arrays:
            return [args[i] for i in self.order]
        out: list = []
        for i in self.order:
            n = self.arrays.get(i)
            if n is None:
                out.append(args[i])
            else:
                items = list(args[i][:n])
                if len(items) < n:
                    raise IndexError(f"{self.msg_cls.msgname}: {n} items expected")
                out.extend(items)
        return out


BATCH_MAX_BYTES = 1472  # one Ethernet MTU of UDP payload (1500 - 20 IP - 8 UDP)


class _FrameSink:
    """What pymavlink's MAVLink.send writes each packed frame to: the connection, or inside
    Link.batch() a buffer flushed as one write whenever the next frame would not fit."""

    def __init__(self, conn, limit: int = BATCH_MAX_BYTES):
        self.conn = conn
        self.limit = limit
        self.buf: bytearray | None = None

    def write(self, data) -> None:
        buf = self.buf
        if buf is None:
            self.conn.write(data)
            return
        if buf and len(buf) + len(data) > self.limit:
            self.flush()
        buf += data

    def flush(self) -> None:
        if self.buf:
            data = bytes(self.buf)
            self.buf.clear()
            self.conn.write(data)


@dataclass
class LinkStats:
    datagrams: int = 0  # UDP datagrams or stream reads
    bytes: int = 0
    frames: int = 0  # valid frames of known messages
    bad_datagrams: int = 0  # datagrams without a single valid frame (dropped)
    bad_frames: int = 0  # bad segments: prefix, CRC, length, truncation, unknown id
    sent: int = 0


def _new_parser(sysid: int, compid: int) -> mavlink2.MAVLink:
    p = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    p.robust_parsing = True
    return p


class _FastDecoder:
    """The common case of valid_messages: a datagram of nothing but whole, unsigned MAVLink 2
    frames of known types, each with a good CRC. Those are decoded here into the message
    objects pymavlink's decode builds (same class, fields, _msgbuf, _payload, _crc, _header; its
    field order and array handling, precomputed per type), without its byte-by-byte parser;
    anything else (a bad byte, a MAVLink 1 or signed frame, an unknown id, a truncated end)
    returns None and the whole datagram goes through pymavlink's robust parser, which counts
    what is bad."""

    def __init__(self):
        self.types: dict[int, tuple] = {}
        for mid, cls in mavlink2.mavlink_map.items():
            lens, orders = list(cls.lengths), list(cls.orders)
            if sum(lens) == len(lens):  # no arrays: field i is item orders[i]
                plan = None
                idx = tuple(orders)
            else:  # pymavlink's array branch: (first item, length) per field
                plan = tuple((sum(lens[:o]), lens[o]) for o in orders)
                idx = None
            has_bytes = any(t == "char" for t in cls.fieldtypes)
            self.types[mid] = (cls, cls.unpacker, cls.unpacker.size, idx, plan, bytes([cls.crc_extra]), has_bytes)

    def decode(self, data: bytes) -> list | None:
        if _mcrf4xx is None:
            return None
        out = []
        i, n = 0, len(data)
        types = self.types
        header = mavlink2.MAVLink_header
        while i < n:
            if n - i < 12 or data[i] != 253 or data[i + 2] != 0:
                return None
            mlen = data[i + 1]
            end = i + 12 + mlen
            if end > n:
                return None
            mid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            spec = types.get(mid)
            if spec is None:
                return None
            cls, unpacker, csize, idx, plan, crc_extra, has_bytes = spec
            crc = data[end - 2] | (data[end - 1] << 8)
            if _mcrf4xx(data[i + 1:end - 2] + crc_extra, 0xFFFF) != crc:
                return None
            payload = data[i + 10:end - 2]
            if mlen < csize:
                payload += bytes(csize - mlen)
            elif mlen > csize:
                payload = payload[:csize]
            t = unpacker.unpack(payload)
            if plan is None:
                tlist = [t[o] for o in idx]
            else:
                tlist = [t[tip] if n == 1 or isinstance(t[tip], bytes) else list(t[tip:tip + n]) for tip, n in plan]
            if has_bytes:
                tlist = [e.rstrip(b"\x00") if isinstance(e, bytes) else e for e in tlist]
            try:
                m = cls(*tlist)
            except Exception:
                return None
            msgbuf = bytearray(data[i:end])
            m._signed = False
            m._msgbuf = msgbuf
            m._payload = msgbuf[6:-2]
            m._crc = crc
            m._header = header(mid, 0, data[i + 3], mlen, data[i + 4], data[i + 5], data[i + 6])
            out.append(m)
            i = end
        return out


_FAST = _FastDecoder()


def valid_messages(data: bytes, sysid: int = 0, compid: int = 0) -> tuple[list, int]:
    """Parse one datagram on its own: (valid messages, bad segments). Used by the link and by
    anything that must predict what the link accepts."""
    fast = _FAST.decode(bytes(data))
    if fast:
        return fast, 0
    return valid_messages_robust(data, sysid, compid)


def valid_messages_robust(data: bytes, sysid: int = 0, compid: int = 0) -> tuple[list, int]:
    """valid_messages by pymavlink's robust parser alone (what the fast path must equal)."""
    p = _new_parser(sysid, compid)
    good, bad = [], 0
    try:
        msgs = p.parse_buffer(data) or []
    except Exception:  # robust parsing should not raise; a parser bug must not crash us
        return [], 1
    for m in msgs:
        t = m.get_type()
        if t == "BAD_DATA" or t.startswith("UNKNOWN"):
            bad += 1
        else:
            good.append(m)
    if p.buf_len() > 0:  # a truncated frame at the end of the datagram
        bad += 1
    return good, bad


class Link:
    """One MAVLink endpoint. `poll()` returns the valid messages received; `mav` has the
    pymavlink *_send helpers (MAVLink 2); `wait(timeout)` blocks until data may be readable."""

    def __init__(
        self,
        url: str,
        source_system: int,
        source_component: int,
        clock: Clock | None = None,
        tlog_path: str | os.PathLike | None = None,
        udp_peer_timeout_s: float = 10.0,
    ):
        self.url = url
        self.clock = clock if clock is not None else SystemClock()
        self.sysid = int(source_system)
        self.compid = int(source_component)
        try:
            conn = mavutil.mavlink_connection(
                url, source_system=self.sysid, source_component=self.compid, autoreconnect=True
            )
        except (OSError, ValueError) as err:
            raise ValueError(f"cannot open MAVLink URL {url!r}: {err}") from err
        self.conn = conn
        # MAVLink 2 on the wire without touching pymavlink's process-wide MAVLINK20 switch
        conn.mav = mavlink2.MAVLink(conn, srcSystem=self.sysid, srcComponent=self.compid)
        conn.mav.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        conn.first_byte = False
        self.mav = conn.mav
        self._sink = _FrameSink(conn)
        self._coalescing = False
        self.mav.file = self._sink  # MAVLink.send writes its frames here
        self.datagram = isinstance(conn, mavutil.mavudp)
        self._server = self.datagram and bool(getattr(conn, "udp_server", False))
        if self.datagram:
            try:
                conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _RCVBUF)
            except OSError:
                pass
            if hasattr(conn, "timeout"):
                conn.timeout = udp_peer_timeout_s
        self._stream_parser = _new_parser(self.sysid, self.compid)
        self.stats = LinkStats()
        self._tlog = open(tlog_path, "wb") if tlog_path is not None else None  # noqa: SIM115
        self.mav.set_send_callback(self._on_send)

    # -- receiving -----------------------------------------------------------------------
    def fileno(self) -> int | None:
        fd = getattr(self.conn, "fd", None)
        return fd if isinstance(fd, int) and fd >= 0 else None

    def wait(self, timeout_s: float) -> None:
        """Sleep until the link may have data or the timeout passes."""
        timeout_s = max(0.0, float(timeout_s))
        fd = self.fileno()
        if fd is None:
            time.sleep(timeout_s)
            return
        try:
            select.select([fd], [], [], timeout_s)
        except (OSError, ValueError):
            time.sleep(min(timeout_s, 0.001))

    def poll(self, max_reads: int = 256) -> list:
        """Read what is pending (at most max_reads datagrams or reads); return valid messages."""
        out: list = []
        for _ in range(max_reads):
            if self.datagram:
                got = self._read_datagram()
                if got is None:
                    break
                out.extend(got)
            else:
                try:
                    data = self.conn.recv(4096)
                except (OSError, ValueError):
                    break
                if not data:
                    break
                self.stats.datagrams += 1
                self.stats.bytes += len(data)
                out.extend(self._parse_stream(bytes(data)))
        if out and self._tlog is not None:
            self._log(out)
        return out

    def _read_datagram(self) -> list | None:
        c = self.conn
        try:
            data, addr = c.port.recvfrom(UDP_MAX)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:  # ECONNREFUSED after an ICMP port-unreachable, etc.
            return None
        self.stats.datagrams += 1
        self.stats.bytes += len(data)
        good, bad = valid_messages(data, self.sysid, self.compid)
        self.stats.bad_frames += bad
        if not good:
            self.stats.bad_datagrams += 1
            return []
        self.stats.frames += len(good)
        if self._server and hasattr(c, "clients"):
            c.clients.add(addr)
            c.clients_last_alive[addr] = time.time()
        elif getattr(c, "broadcast", False):
            c.last_address = addr
        return good

    def _parse_stream(self, data: bytes) -> list:
        p = self._stream_parser
        try:
            msgs = p.parse_buffer(data) or []
        except Exception:
            self._stream_parser = _new_parser(self.sysid, self.compid)
            self.stats.bad_frames += 1
            return []
        good = []
        for m in msgs:
            t = m.get_type()
            if t == "BAD_DATA" or t.startswith("UNKNOWN"):
                self.stats.bad_frames += 1
            else:
                good.append(m)
        self.stats.frames += len(good)
        return good

    # -- sending -------------------------------------------------------------------------
    def send(self, msg) -> None:
        self.mav.send(msg)

    def send_fields(self, packer: FramePacker, *values) -> None:
        """Send one message from its field values (the order of pymavlink's <name>_encode):
        what `send(mav.<name>_encode(*values))` sends, packed by `packer` (pymavlink itself
        where the link signs or no fast CRC is installed)."""
        mav = self.mav
        if _mcrf4xx is None or mav.signing.sign_outgoing:
            mav.send(packer.msg_cls(*values))
            return
        get = packer.get
        payload = packer.struct.pack(*(get(values) if get is not None else packer.values(values)))
        body = payload.rstrip(b"\x00") or payload[:1]
        mid = packer.msgid
        header = _HEADER_V2.pack(253, len(body), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF,
                                 mid >> 16)
        frame = header + body + _CRC.pack(_mcrf4xx(header[1:] + body + packer.crc_extra, 0xFFFF))
        self._sink.write(frame)
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)
        self.stats.sent += 1
        if self._tlog is not None:
            self._log_frame(frame)

    def coalesce(self, on: bool) -> None:
        """on: keep the frames sent from now on (batches included) buffered, written only when
        the next would not fit BATCH_MAX_BYTES; off: write what is buffered now. The lockstep
        SITL coalesces the ticks of a step its companion waits out anyway (fewer datagrams,
        fewer wake-ups on both sides) and writes them before it waits."""
        sink = self._sink
        if on:
            if sink.buf is None:
                sink.buf = bytearray()
            self._coalescing = True
        elif self._coalescing:
            self._coalescing = False
            sink.flush()
            sink.buf = None

    @contextmanager
    def batch(self) -> Iterator[None]:
        """Frames sent inside go out together (as few writes as fit BATCH_MAX_BYTES), in order,
        when the block ends."""
        sink = self._sink
        if sink.buf is not None:  # nested: the outer block sends
            yield
            return
        sink.buf = bytearray()
        try:
            yield
        finally:
            sink.flush()
            sink.buf = None

    def _on_send(self, msg) -> None:
        self.stats.sent += 1
        if self._tlog is not None:
            self._log([msg])

    def _log_frame(self, frame: bytes) -> None:
        try:
            self._tlog.write(struct.pack(">Q", int(self.clock.unix() * 1e6)) + frame)
        except (OSError, ValueError, TypeError):
            pass

    def _log(self, msgs) -> None:
        usec = int(self.clock.unix() * 1e6)
        for m in msgs:
            try:
                self._tlog.write(struct.pack(">Q", usec) + bytes(m.get_msgbuf()))
            except (OSError, ValueError, TypeError):
                pass

    @property
    def peers(self) -> int:
        """UDP server: how many peers we stream to (others: 1)."""
        return len(getattr(self.conn, "clients", ())) if self._server else 1

    def close(self) -> None:
        if self._tlog is not None:
            try:
                self._tlog.close()
            except OSError:
                pass
            self._tlog = None
        try:
            self.conn.close()
        except Exception:
            pass
