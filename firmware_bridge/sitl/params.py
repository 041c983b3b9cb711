"""The SITL's side of the PARAM protocol (docs/mavlink.md, "Parameters") over
firmware_bridge.params.ParamStore: PARAM_REQUEST_LIST (sent a few per tick; a repeated request
restarts the list), PARAM_REQUEST_READ (by name or index; `_HASH_CHECK` answers the store's
CRC), PARAM_SET (a refused value changes nothing and the current one comes back, with a
STATUSTEXT giving the reason; accepted gains go to the running controller at once).
All MAV_PARAM_TYPE_REAL32.
"""

from __future__ import annotations

from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from firmware_bridge.params import HASH_CHECK, ParamStore

M = mavlink
UINT16_MAX = 65535  # param_index of a value outside the list (_HASH_CHECK): index -1 as uint16


def param_id(raw) -> str:
    """A PARAM_* param_id field as a name (NUL-terminated, at most 16 characters)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0][:16]


class ParamServer:
    """The parameter list being sent, and the sending."""

    def __init__(self, store: ParamStore, mav, per_tick: int):
        self.store = store
        self.mav = mav
        self.per_tick = per_tick
        self.queue: deque[int] = deque()

    def send(self, idx: int) -> None:
        s = self.store.specs[idx]
        self.mav.param_value_send(s.name.encode(), self.store.value(idx), M.MAV_PARAM_TYPE_REAL32,
                                  len(self.store), idx)

    def send_queued(self) -> None:
        """At most per_tick PARAM_VALUE of a list in progress (called once per tick)."""
        for _ in range(min(self.per_tick, len(self.queue))):
            self.send(self.queue.popleft())


def handle_request_list(ap, msg) -> None:
    if not ap.for_us(msg.target_system, msg.target_component):
        ap.stats.foreign += 1
        return
    ap.param_server.queue = deque(range(len(ap.params)))  # a repeated request restarts the list


def handle_request_read(ap, msg) -> None:
    if not ap.for_us(msg.target_system, msg.target_component):
        ap.stats.foreign += 1
        return
    store = ap.params
    idx = int(msg.param_index)
    if idx < 0:
        name = param_id(msg.param_id)
        if name == HASH_CHECK:
            ap.mav.param_value_send(HASH_CHECK.encode(), store.hash_value(), M.MAV_PARAM_TYPE_REAL32,
                                    len(store), UINT16_MAX)
            return
        idx = store.index_of(name)
    if not 0 <= idx < len(store):
        ap.stats.rejected += 1
        return
    ap.param_server.send(idx)


def handle_set(ap, msg) -> None:
    if not ap.for_us(msg.target_system, msg.target_component):
        ap.stats.foreign += 1
        return
    name = param_id(msg.param_id)
    idx = ap.params.index_of(name)
    if idx < 0:
        ap.stats.rejected += 1
        return
    ok, reason = ap.params.set(name, msg.param_value)
    if ok:
        ap.controller.set_gains(ap.params.gains)
    else:
        ap.stats.rejected += 1
        ap.statustext(M.MAV_SEVERITY_WARNING, reason[:50])
    ap.param_server.send(idx)
