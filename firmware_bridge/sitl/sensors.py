"""The SITL's sensor buffer: what the simulator measured since the streams last sent it, and
when each sensor last spoke (for SYS_STATUS health and the pre-arm check)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.measurements import AttitudeSample, BaroReading, DepthReading, ImuSample, PositionFix, UsblFix


@dataclass
class SensorBuffer:
    imu: list = field(default_factory=list)
    att: AttitudeSample | None = None
    pos_fix: PositionFix | None = None
    usbl_fix: UsblFix | None = None
    baro: BaroReading | None = None
    depth: DepthReading | None = None
    pos_fix_t: float = -math.inf
    usbl_fix_t: float = -math.inf
    imu_t: float = -math.inf
    att_t: float = -math.inf
    pressure_t: float = -math.inf
    nofix_sent: dict = field(default_factory=dict)
    ranges: tuple[np.ndarray, str] | None = None
    ranges_t: float = -math.inf

    def collect(self, measurements) -> None:
        for m in measurements:
            if isinstance(m, ImuSample):
                self.imu.append(m)
                self.imu_t = m.t_s
            elif isinstance(m, AttitudeSample):
                self.att, self.att_t = m, m.t_s
            elif isinstance(m, PositionFix):
                self.pos_fix, self.pos_fix_t = m, m.t_s
            elif isinstance(m, UsblFix):
                self.usbl_fix, self.usbl_fix_t = m, m.t_s
            elif isinstance(m, BaroReading):
                self.baro, self.pressure_t = m, m.t_s
            elif isinstance(m, DepthReading):
                self.depth, self.pressure_t = m, m.t_s

    def fix_age_s(self, t_s: float) -> float:
        """Vehicle seconds since the last position fix (air positioning or USBL)."""
        return t_s - max(self.pos_fix_t, self.usbl_fix_t)
