"""The one parameter mechanism (PX4 style, docs/design.md): a frozen dataclass field declared with
`param(default, unit, min, max, doc)`, checked by `validate(self)` in `__post_init__`. The
controller gains, the EKF, the supervisor and the MAVLink bridge declare theirs this way, so a
parameter's unit and bounds are written once, where it is defined, and the bridge's PARAM
protocol, the CLI's NAME=VALUE overrides and the docs read them from there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, field, fields


def param(default, unit: str, lo: float, hi: float, doc: str):
    """A parameter: default value with unit, bounds [lo, hi] and a one-line description.
    A tuple default declares a vector parameter, each component within the same bounds."""
    return field(default=default, metadata={"unit": unit, "min": lo, "max": hi, "doc": doc})


def is_param(f) -> bool:
    return "unit" in f.metadata


def _is_int(f) -> bool:
    return f.type in ("int", int)


def validate(obj, label: str | None = None) -> None:
    """ValueError naming the field, the value and the bounds, for any declared parameter of obj
    that is not a finite number (an integer where declared int) within its bounds."""
    name = label or type(obj).__name__
    for f in fields(obj):
        if not is_param(f):
            continue
        val = getattr(obj, f.name)
        lo, hi, unit = f.metadata["min"], f.metadata["max"], f.metadata["unit"]
        vals = val if isinstance(val, tuple) else (val,)
        if isinstance(f.default, tuple) and len(vals) != len(f.default):
            raise ValueError(f"{name}.{f.name}: {len(vals)} values, need {len(f.default)}")
        for x in vals:
            if isinstance(x, bool) or not isinstance(x, int | float) or (_is_int(f) and not isinstance(x, int)):
                what = "an integer" if _is_int(f) else "a number"
                raise ValueError(f"{name}.{f.name} must be {what}, got {x!r}")
            if not math.isfinite(x):
                raise ValueError(f"{name}.{f.name}: {x!r} is not finite")
            if not lo <= x <= hi:
                raise ValueError(f"{name}.{f.name}: {x!r} outside [{lo}, {hi}] {unit} ({f.metadata['doc']})")


def describe(cls) -> list[dict]:
    """One dict per declared parameter: name, default, unit, min, max, doc."""
    return [{"name": f.name, "default": f.default, **f.metadata} for f in fields(cls) if is_param(f)]


def with_overrides(obj, items: list[str], label: str | None = None):
    """A copy of obj with NAME=VALUE overrides of scalar parameters (ValueError naming a bad
    name or value; the bounds are checked by the copy's own validation)."""
    name = label or type(obj).__name__
    known = {f.name: f for f in fields(obj) if is_param(f) and not isinstance(f.default, tuple)}
    values = asdict(obj)
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or key not in known:
            raise ValueError(f"{name} {item!r}: use NAME=VALUE with NAME one of {', '.join(known)}")
        try:
            values[key] = int(text) if _is_int(known[key]) else float(text)
        except ValueError:
            raise ValueError(f"{name}.{key}: {text!r} is not a number") from None
    return type(obj)(**values)
