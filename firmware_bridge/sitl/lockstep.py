"""Lockstep between the SITL and a companion that asks for it (docs/mavlink.md, "Lockstep").

The mechanism is explicit: a client opts in with COMMAND_LONG LOCKSTEP_COMMAND (MAV_CMD_USER_1,
31010) param1 = 1 (param1 = 0 opts out); the SITL answers ACCEPTED when lockstep is on
(--speedup != 1 or --lockstep on), DENIED otherwise. From then on, while armed in GUIDED, a
SET_POSITION_TARGET_LOCAL_NED *from that client* (its system and component id) whose time_boot_ms
is a vehicle instant the SITL has reached is a lockstep stamp: the sim may run at most
`period_s` of vehicle time past it and waits there for the next one. Any other client's
time_boot_ms, and a stamp from the future (a host clock, as MAVSDK sends), is not a stamp: such
setpoints are flown as they come and never hold the sim back, so a client that does not speak
lockstep runs at the requested speedup. Without a stamp for `grace_s` of wall time the sim runs
free until the next one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_bridge.setpoints import LOCKSTEP_COMMAND

__all__ = ["LOCKSTEP_COMMAND", "Lockstep"]


@dataclass
class Lockstep:
    enabled: bool
    period_s: float
    grace_s: float
    client: tuple[int, int] | None = None  # (system, component) that opted in
    stamp_s: float = -math.inf  # the vehicle time of the last stamp
    stamp_wall: float = -math.inf  # the wall time it arrived
    future_stamps: int = 0  # stamps from the client that lie ahead of vehicle time (refused)

    def opt_in(self, source: tuple[int, int], on: bool) -> bool:
        if not self.enabled:
            return False
        if on:
            self.client = source
        elif self.client == source:
            self.client = None
            self.release()
        return True

    def engage(self, t_s: float, wall: float) -> None:
        """Armed in GUIDED: wait (up to the grace time) for the client's first stamp."""
        if self.client is not None:
            self.stamp_s, self.stamp_wall = t_s - self.period_s, wall

    def release(self) -> None:
        self.stamp_s, self.stamp_wall = -math.inf, -math.inf

    def on_setpoint(self, source: tuple[int, int], stamp_ms: int, t_s: float, wall: float) -> bool:
        """A setpoint arrived; True when its time_boot_ms counts as a lockstep stamp."""
        if not self.enabled or source != self.client or stamp_ms <= 0:
            return False
        stamp = stamp_ms * 1e-3
        if stamp > t_s + 1e-3:
            self.future_stamps += 1
            return False
        if stamp >= self.stamp_s or wall - self.stamp_wall > self.grace_s:
            self.stamp_s = stamp
        self.stamp_wall = wall
        return True

    def active(self, wall: float, guided_armed: bool) -> bool:
        return self.enabled and guided_armed and wall - self.stamp_wall <= self.grace_s

    def blocked(self, t_s: float, dt_s: float, wall: float, guided_armed: bool) -> bool:
        return self.active(wall, guided_armed) and t_s + dt_s > self.stamp_s + self.period_s + 1e-6

    def ticks_left(self, t_s: float, dt_s: float) -> int:
        return int(round((self.stamp_s + self.period_s - t_s) / dt_s))
