"""Where the navigator's position and yaw come from: ground truth or an estimator.

A Localizer turns the sim's measurement messages into a position/yaw estimate each 0.2 s step.
"truth" lives here. "ekf" is the filter in huauv_stack.ekf, which sits above sim in the layer
order, so it is looked up by name at env construction (the one place sim reaches up, done
lazily so that sim imports and runs without it).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Estimate:
    position_m: np.ndarray  # (3,) world
    yaw_rad: float
    position_cov: np.ndarray  # (3, 3)
    yaw_var: float


class Localizer(Protocol):
    def reset(self, sim) -> None: ...

    def update(self, sim) -> Estimate: ...


def yaw_of_quat(q) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class TruthLocalizer:
    """The simulator's ground truth (what the paper fed its policies)."""

    def reset(self, sim) -> None:
        sim.drain_measurements()

    def update(self, sim) -> Estimate:
        sim.drain_measurements()
        st = sim.d.qpos
        return Estimate(st[0:3].copy(), yaw_of_quat(st[3:7]), np.zeros((3, 3)), 0.0)


# name -> "module:attribute" of a zero-argument-or-(noise) factory
_REGISTRY = {"truth": "sim.localization:TruthLocalizer", "ekf": "huauv_stack.ekf.localizer:EkfLocalizer"}


def make_localizer(name: str, noise=None) -> Localizer:
    if name not in _REGISTRY:
        raise ValueError(f"localization must be one of {sorted(_REGISTRY)}, got {name!r}")
    mod, attr = _REGISTRY[name].split(":")
    cls = getattr(importlib.import_module(mod), attr)
    return cls() if name == "truth" else cls(noise=noise)


def needs_nav_sensors(name: str) -> bool:
    return name != "truth"
