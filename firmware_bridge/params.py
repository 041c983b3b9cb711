"""The SITL's parameters: the controller gains (controllers.gains, with their units and bounds)
and the bridge's own (setpoint timeout, speed limits, RTL and LAND, the battery), served over the MAVLink parameter
protocol as MAV_PARAM_TYPE_REAL32.

Names: CTL_A_* (air gain set), CTL_W_* (water gain set), CTL_* (shared), GUID_* (guided-mode
glue). A vector gain is three parameters with _X, _Y, _Z suffixes (world axes for the
position and velocity gains, body axes for attitude and rate). A PARAM_SET outside a
parameter's [min, max], not finite, or refused by the controller's own validation (e.g. the
medium hysteresis must keep exit < enter) changes nothing: the current value is sent back in
PARAM_VALUE, as the protocol specifies, with a STATUSTEXT saying why.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, fields, replace

from controllers.gains import ControllerGains, GainSet
from controllers.guided import NAV_YAW_RATE_MAX_RADPS
from controllers.parameters import is_param, param, validate

_SET_CODES = {
    "position_gain_npm": "POS_P",
    "velocity_gain_nspm": "VEL_P",
    "integral_gain_npms": "POS_I",
    "attitude_gain_nmprad": "ATT_P",
    "rate_gain_nmsprad": "RATE_P",
    "max_tilt_deg": "TILT_MAX",
    "velocity_tau_s": "VEL_TAU",
    "tilt_ramp_force_n": "TILT_RAMP",
    "max_yaw_rate_radps": "YAWR_MAX",
}
_SHARED_CODES = {
    "water_enter_fraction": "MED_ENTER",
    "water_exit_fraction": "MED_EXIT",
    "position_leash_m": "POS_LEASH",
    "yaw_leash_rad": "YAW_LEASH",
    "integral_limit_n": "POS_I_LIM",
    "air_thrust_floor_fraction": "THR_FLOOR",
    "reverse_hysteresis_n": "REV_HYST",
}
_AXES = ("X", "Y", "Z")
HASH_CHECK = "_HASH_CHECK"
MAX_NAME = 16


@dataclass(frozen=True)
class ParamSpec:
    name: str
    unit: str
    default: float
    min: float
    max: float
    doc: str
    # where the value lives: ("gains", set_name or "", field, axis index or -1) or ("bridge", key)
    target: tuple


@dataclass(frozen=True)
class BridgeParams:
    """The guided-mode glue's own settings (controllers.parameters declarations)."""

    setpoint_timeout_s: float = param(
        3.0, "s", 0.1, 60.0, "velocity setpoint timeout: stop and hold after this long without one (ArduPilot: 3 s)")
    max_speed_xy_mps: float = param(1.0, "m/s", 0.05, 3.0, "horizontal speed limit of guided targets")
    max_speed_z_mps: float = param(0.5, "m/s", 0.05, 3.0, "vertical speed limit of guided targets")
    max_yaw_rate_radps: float = param(
        NAV_YAW_RATE_MAX_RADPS, "rad/s", 0.05, 3.0,
        "yaw rate limit of guided targets (default: the action's 0.25 rad per 0.2 s step)")
    position_p_gain_ps: float = param(
        0.5, "1/s", 0.05, 5.0, "position target -> velocity gain (position targets in GUIDED, RTL, LAND)")
    rtl_altitude_m: float = param(
        2.0, "m", 0.3, 50.0, "RTL: height above the water surface to climb to and return home at")
    land_speed_mps: float = param(0.3, "m/s", 0.05, 1.0, "LAND: vertical speed toward the water surface")
    battery_capacity_mah: float = param(5200.0, "mAh", 100.0, 100000.0, "battery capacity (4S LiPo model)")

    def __post_init__(self) -> None:
        validate(self)


_BRIDGE_CODES = {
    "setpoint_timeout_s": "GUID_TIMEOUT",
    "max_speed_xy_mps": "GUID_SPD_XY",
    "max_speed_z_mps": "GUID_SPD_Z",
    "max_yaw_rate_radps": "GUID_YAWR_MAX",
    "position_p_gain_ps": "GUID_POS_P",
    "rtl_altitude_m": "RTL_ALT",
    "land_speed_mps": "LAND_SPEED",
    "battery_capacity_mah": "BATT_CAPACITY",
}


def _code_of(field_name: str) -> str:
    """Short code of a gain field not in the tables (new fields get a name, never a crash)."""
    parts = [p for p in field_name.split("_") if p not in ("npm", "nspm", "npms", "nmprad", "nmsprad",
                                                            "deg", "s", "n", "m", "rad", "radps")]
    return "_".join(p[:4].upper() for p in parts)[:9]


def _specs(gains: ControllerGains, bridge: BridgeParams) -> list[ParamSpec]:
    out: list[ParamSpec] = []
    defaults = ControllerGains()
    for set_name, prefix in (("air", "CTL_A_"), ("water", "CTL_W_")):
        gs = getattr(gains, set_name)
        dflt = getattr(defaults, set_name)
        for f in fields(GainSet):
            if not is_param(f):
                continue
            code = prefix + _SET_CODES.get(f.name, _code_of(f.name))
            md = f.metadata
            val, dv = getattr(gs, f.name), getattr(dflt, f.name)
            if isinstance(val, tuple):
                for i in range(len(val)):
                    out.append(ParamSpec(f"{code}_{_AXES[i]}", md["unit"], float(dv[i]), md["min"], md["max"],
                                         f"{set_name}: {md['doc']}", ("gains", set_name, f.name, i)))
            else:
                out.append(ParamSpec(code, md["unit"], float(dv), md["min"], md["max"],
                                     f"{set_name}: {md['doc']}", ("gains", set_name, f.name, -1)))
    for f in fields(ControllerGains):
        if not is_param(f):
            continue
        md = f.metadata
        out.append(ParamSpec("CTL_" + _SHARED_CODES.get(f.name, _code_of(f.name)), md["unit"],
                             float(getattr(defaults, f.name)), md["min"], md["max"], md["doc"],
                             ("gains", "", f.name, -1)))
    for f in fields(BridgeParams):
        md = f.metadata
        out.append(ParamSpec(_BRIDGE_CODES[f.name], md["unit"], float(f.default), md["min"], md["max"], md["doc"],
                             ("bridge", f.name)))
    names = [s.name for s in out]
    if len(set(names)) != len(names) or max(len(n) for n in names) > MAX_NAME:
        raise ValueError(f"parameter names must be unique and at most {MAX_NAME} characters: {names}")
    return out


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


class ParamStore:
    """Named float parameters backed by ControllerGains and BridgeParams (immutable objects,
    replaced whole on every accepted set)."""

    def __init__(self, gains: ControllerGains | None = None, bridge: BridgeParams | None = None):
        self.gains = gains if gains is not None else ControllerGains()
        self.bridge = bridge if bridge is not None else BridgeParams()
        self.specs = _specs(self.gains, self.bridge)
        self._index = {s.name: i for i, s in enumerate(self.specs)}

    def __len__(self) -> int:
        return len(self.specs)

    def index_of(self, name: str) -> int:
        return self._index.get(name, -1)

    def value(self, i: int) -> float:
        t = self.specs[i].target
        if t[0] == "bridge":
            return float(getattr(self.bridge, t[1]))
        _, set_name, field_name, axis = t
        obj = getattr(self.gains, set_name) if set_name else self.gains
        v = getattr(obj, field_name)
        return float(v[axis] if axis >= 0 else v)

    def values(self) -> list[float]:
        return [self.value(i) for i in range(len(self.specs))]

    def set(self, name: str, value: float) -> tuple[bool, str]:
        """Apply one value; (True, "") or (False, reason). Nothing changes on refusal."""
        i = self.index_of(name)
        if i < 0:
            return False, f"unknown parameter {name!r}"
        s = self.specs[i]
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            return False, f"{name}: {value!r} is not a number"
        if not math.isfinite(v):
            return False, f"{name}: {v} is not finite"
        # float32 on the wire: compare the bounds as float32 too, so a bound itself is accepted
        if not _f32(s.min) <= v <= _f32(s.max):
            return False, f"{name}: {v:g} outside [{s.min:g}, {s.max:g}] {s.unit}"
        t = s.target
        try:
            if t[0] == "bridge":
                self.bridge = replace(self.bridge, **{t[1]: v})
                return True, ""
            _, set_name, field_name, axis = t
            obj = getattr(self.gains, set_name) if set_name else self.gains
            old = getattr(obj, field_name)
            v = min(max(v, s.min), s.max)  # a float32 bound may lie just outside the float64 one
            new_val = tuple(v if k == axis else old[k] for k in range(len(old))) if axis >= 0 else v
            new_obj = replace(obj, **{field_name: new_val})
            self.gains = replace(self.gains, **{set_name: new_obj}) if set_name else new_obj
        except ValueError as err:  # the dataclasses' own validation (cross-field rules)
            return False, f"{name}: {err}"
        return True, ""

    def hash_value(self) -> float:
        """PX4-style _HASH_CHECK: 30 bits of a CRC32 of every name and float32 value, sent as
        the float with the same bits (the top two bits cleared keep it finite). Equal hashes
        mean equal parameter sets."""
        crc = 0
        for s, v in zip(self.specs, self.values(), strict=True):
            crc = zlib.crc32(s.name.encode() + struct.pack("<f", v), crc)
        return struct.unpack("<f", struct.pack("<I", crc & 0x3FFFFFFF))[0]

    def table(self) -> list[dict]:
        return [
            {"name": s.name, "value": self.value(i), "default": s.default, "min": s.min, "max": s.max,
             "unit": s.unit, "doc": s.doc}
            for i, s in enumerate(self.specs)
        ]
