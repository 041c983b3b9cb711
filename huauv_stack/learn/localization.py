"""Where the env's observation takes the position and yaw from: ground truth or the EKF.

A Localizer turns the sim's measurement messages into a position/yaw estimate each 0.2 s step.
"truth" is the simulator's state (what the paper fed its policies); "ekf" is the companion's
filter (huauv_stack/companion/ekf), fed exactly as the vehicle feeds it (docs/design.md).

`localization="ekf"`: each 0.2 s step it drains the simulator's measurement messages (`sim.drain_measurements()`),
feeds them to a `RelativeEkf` in time order and returns the estimate. It touches the simulator
only through that call, its clock, its water level and, once per episode, the start (below).

Start of an episode: a real vehicle's filter has converged on the pad (or at the launch point)
before the mission begins; the simulator's messages only start with the first tick. So `reset`
initialises the filter at the start with the covariance of the medium's position source (one
positioning fix in air, one USBL fix underwater, at rest) and an initial error drawn from that
same covariance with the simulator's seeded generator: the filter starts consistent, and no
better than one fix would make it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers.measurements import AttitudeSample
from controllers.noise import NoiseProfile, profile
from controllers.rotation import yaw_of_quat
from huauv_stack.companion.ekf.filter import RelativeEkf, initial_covariance
from huauv_stack.companion.ekf.params import EkfParams


@dataclass(frozen=True)
class Estimate:
    position_m: np.ndarray  # (3,) world
    yaw_rad: float
    position_cov: np.ndarray  # (3, 3)
    yaw_var: float


class Localizer(Protocol):
    def reset(self, sim) -> None: ...

    def update(self, sim) -> Estimate: ...


class TruthLocalizer:
    """The simulator's ground truth (what the paper fed its policies)."""

    def reset(self, sim) -> None:
        sim.drain_measurements()

    def update(self, sim) -> Estimate:
        sim.drain_measurements()
        st = sim.d.qpos
        return Estimate(st[0:3].copy(), yaw_of_quat(st[3:7]), np.zeros((3, 3)), 0.0)


class EkfLocalizer:
    def __init__(
        self,
        noise: NoiseProfile | str | None = None,
        log_innovations: bool = False,
        **param_overrides,
    ):
        self.noise = profile(noise or "tank") if not isinstance(noise, NoiseProfile) else noise
        self.log_innovations = log_innovations
        self.param_overrides = param_overrides
        self.ekf: RelativeEkf | None = None

    def reset(self, sim) -> None:
        sim.drain_measurements()
        water_z = float(sim.water_z)
        params = EkfParams.from_profile(self.noise, water_z_m=water_z, **self.param_overrides)
        self.ekf = RelativeEkf(params, log_innovations=self.log_innovations)
        pos = np.asarray(sim.d.qpos[0:3], float)
        n = self.noise
        if pos[2] - water_z > 0.0:
            sigma = np.asarray(n.positioning.sigma_m, float)
        else:
            slant = float(np.linalg.norm(pos - np.asarray(n.usbl.transceiver_m)))
            sigma = np.full(3, n.usbl.sigma_floor_m + n.usbl.sigma_fraction_of_range * slant)
        x0 = np.zeros(9)
        x0[0:3] = pos + sigma * sim.rng.standard_normal(3)
        self.ekf.initialize(x0, initial_covariance(sigma, params), float(sim.time_s))
        q = np.asarray(sim.d.qpos[3:7], float)  # what the autopilot reports, as the sim does
        self.ekf.set_attitude(AttitudeSample(float(sim.time_s), q))

    def update(self, sim) -> Estimate:
        if self.ekf is None:
            self.reset(sim)
        ekf = self.ekf
        ekf.process_all(sim.drain_measurements())
        ekf.predict_to(float(sim.time_s))
        return Estimate(
            ekf.position, ekf.yaw, ekf.position_cov, ekf.params.yaw_sigma_rad**2
        )


LOCALIZATIONS = ("truth", "ekf")


def make_localizer(name: str, noise=None) -> Localizer:
    if name == "truth":
        return TruthLocalizer()
    if name == "ekf":
        return EkfLocalizer(noise=noise)
    raise ValueError(f"localization must be one of {LOCALIZATIONS}, got {name!r}")


def needs_nav_sensors(name: str) -> bool:
    return name != "truth"
