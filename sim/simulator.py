"""The HUAUV simulator: MuJoCo rigid-body physics at 500 Hz plus the medium forces of
sim.medium, applied each control tick (zero-order hold over the physics sub-steps).

One control tick: read the state -> call the inner-loop hook (a controller returning rotor
speed commands) -> motor lag at each rotor's immersion -> thrust to the actuators; buoyancy,
implicit drag, wind, added mass (Kirchhoff's equations, sim.medium.tick_wrench) to xfrc_applied
-> mj_step(nstep = physics steps per tick) -> medium for the next tick (submersion, momentum
conserved where the added mass grows, buoyancy, rotor immersion) -> sample the navigation
sensors that are due.

Two implementations of that tick, with the same physics: the numpy reference (_tick, in this
file, on the functions of sim.medium) and the C kernel of sim.fast, which runs a whole step(...)
of ticks per call (and, with a sim.fast.ControllerHook, the geometric controller's generated C
inside it). SimConfig.backend picks one ("auto": the kernel when it is built). Both give the
same trajectories to rounding (tests/test_sim_fast.py); see docs/performance.md.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from controllers.measurements import Measurement
from controllers.noise import NoiseProfile, profile
from controllers.params import DEFAULT_VEHICLE, VehicleParams
from controllers.types import RotorCommand, VehicleState
from sim import medium
from sim.fast import hook as fast_hook
from sim.fast import loader as fast
from sim.fast import nav as fast_nav
from sim.model import PHYSICS_DT_S, build_model
from sim.nav_sensors import NavSensors
from sim.scenario import Scenario
from sim.sensors import RangeSensors, reduce_to_obs

Controller = Callable[[VehicleState, float], RotorCommand]

_S = fast.STATE
(_S_ROTOR_SPEED, _S_ROTOR_CMD, _S_THRUST, _S_TORQUE_EQ, _S_BUOYANCY, _S_BUOYANCY_T, _S_FRAC,
 _S_ROTOR_WATER, _S_ROT, _S_WIND, _S_CONTACT) = (
    _S[k] for k in ("rotor_speed", "rotor_cmd", "thrust", "torque_eq", "buoyancy", "buoyancy_torque",
                    "frac", "rotor_water", "rot", "wind", "contact"))


_MJ_LOG = logging.getLogger("sim.mujoco")
# MuJoCo warnings seen by this process (first line of the message -> count). MuJoCo's default
# handler appends each to MUJOCO_LOG.TXT in the working directory; ours logs them instead.
MUJOCO_WARNINGS: Counter[str] = Counter()


def _on_mujoco_warning(msg: str) -> None:
    MUJOCO_WARNINGS[msg.split(" Time =")[0]] += 1
    _MJ_LOG.warning("MuJoCo: %s", msg)


def install_mujoco_warning_handler() -> None:
    """Count and log MuJoCo's warnings (logger "sim.mujoco") instead of letting MuJoCo write
    MUJOCO_LOG.TXT into the user's folder; a handler someone else installed is kept."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_on_mujoco_warning)


def _finite_vector(what: str, value, n: int) -> np.ndarray:
    """value as a new float vector of n finite numbers, or a one-line ValueError naming it."""
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what}: {value!r} is not {n} numbers ({exc})") from None
    if a.shape != (n,):
        raise ValueError(f"{what}: {a.size} values, expected {n}")
    if not np.isfinite(a).all():
        raise ValueError(f"{what}: {a.tolist()} is not finite")
    return a


@dataclass(frozen=True)
class SimConfig:
    control_hz: float = 100.0  # inner loop and medium-force rate; must divide 500 Hz
    wind: bool = False  # OU gusts in air
    wind_mean_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_sigma_mps: float = 0.5  # stationary std of each gust component
    wind_tau_s: float = 2.0  # gust correlation time
    current_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # steady water current, world
    noise: str | NoiseProfile = "tank"
    nav_sensors: bool = True  # IMU, positioning, USBL, depth, baro messages
    sensor_noise: bool = True  # False: ranges exact (for analytic checks)
    params: VehicleParams = field(default=DEFAULT_VEHICLE)
    # "auto": the C kernel of sim.fast when built (HUAUV_SIM_BACKEND overrides), "c": the kernel
    # or an error, "numpy": the reference path.
    backend: str = "auto"

    def physics_steps_per_tick(self) -> int:
        k = 1.0 / (self.control_hz * PHYSICS_DT_S)
        if self.control_hz <= 0 or abs(k - round(k)) > 1e-9:
            raise ValueError(
                f"control_hz={self.control_hz}: the control period must be a whole multiple of "
                f"the {PHYSICS_DT_S * 1e3:.0f} ms physics step (e.g. 50, 100, 125, 250, 500 Hz)"
            )
        return int(round(k))


class Simulator:
    def __init__(self, scenario: Scenario, config: SimConfig = SimConfig(), seed: int = 0):
        install_mujoco_warning_handler()
        self.scenario = scenario
        self.config = config
        self.p = config.params
        self.n_sub = config.physics_steps_per_tick()
        self.dt_ctrl_s = self.n_sub * PHYSICS_DT_S
        self.m = build_model(scenario, self.p)
        self.d = mujoco.MjData(self.m)
        self.body_id = self.m.body("huauv").id
        self.water_z = scenario.tank.water_z
        noise = profile(config.noise) if isinstance(config.noise, str) else config.noise
        self.noise = noise
        rn = noise.ranges
        if not config.sensor_noise:
            rn = type(rn)(lidar_sigma_m=0.0, sonar_speckle=0.0, surface_dropout_prob=0.0,
                          lidar_max_range_m=rn.lidar_max_range_m, sonar_max_range_m=rn.sonar_max_range_m,
                          surface_band_m=rn.surface_band_m)
        self.ranges = RangeSensors(self.m, rn, self.body_id, self.water_z)
        self._grid = medium.hull_grid(self.p)
        self._rotor_pos_b = np.array(self.p.rotor_positions_m()).T  # (3, 4)
        self._kf_air = self.p.thrust_coeff_air_nps2
        self._rot = np.zeros(9)
        self._controller: Controller | None = None
        self._frozen: np.ndarray | None = None
        self._fast = self._make_fast(config.backend)
        self._fast_ranges = (
            None if self._fast is None else fast.ObsRanges(self._fast._lib, self)
        )
        self.backend = "numpy" if self._fast is None else "c"
        self.seed(seed)
        self.reset()

    # The kernel holds raw pointers into this m and d: pickles carry neither, and a copy gets
    # its own kernel bound to its own m and d.
    def __getstate__(self):
        state = self.__dict__.copy()
        state["_fast"] = state["_fast_ranges"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self.backend == "c":
            lib = fast.load_library(required=True)
            self._fast = fast.FastKernel(lib, self)
            self._fast_ranges = fast.ObsRanges(lib, self)

    # -- lifecycle -----------------------------------------------------------------------
    def seed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        # The wind gusts draw from their own stream (child of the same seed), so the gust
        # sequence does not depend on how many sensor samples were drawn in between.
        self._wind_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])

    def _make_fast(self, backend: str) -> fast.FastKernel | None:
        if backend not in ("auto", "c", "numpy"):
            raise ValueError(f"backend must be 'auto', 'c' or 'numpy', got {backend!r}")
        if backend == "auto":
            backend = fast.backend_request()
        if backend == "numpy":
            return None
        lib = fast.load_library(required=backend == "c")
        return None if lib is None else fast.FastKernel(lib, self)

    def reset(
        self,
        position_m=(0.0, 0.0, 1.0),
        yaw_rad: float = 0.0,
        velocity_mps=(0.0, 0.0, 0.0),
        rotor_speed_radps: float | None = None,
    ) -> None:
        position_m = _finite_vector("reset position_m", position_m, 3)
        velocity_mps = _finite_vector("reset velocity_mps", velocity_mps, 3)
        if not math.isfinite(float(yaw_rad)):
            raise ValueError(f"reset yaw_rad: {yaw_rad} is not finite")
        if rotor_speed_radps is not None and not math.isfinite(float(rotor_speed_radps)):
            raise ValueError(f"reset rotor_speed_radps: {rotor_speed_radps} is not finite")
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[0:3] = position_m
        self.d.qpos[3:7] = (math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2))
        self.d.qvel[0:3] = velocity_mps
        mujoco.mj_forward(self.m, self.d)
        in_air = position_m[2] > self.water_z + self.p.hull_size_m[2]
        if rotor_speed_radps is None:
            rotor_speed_radps = self.p.hover_rotor_speed_air_radps() if in_air else 0.0
        self.rotor_speed_radps = np.full(4, float(rotor_speed_radps))
        self.rotor_cmd_radps = self.rotor_speed_radps.copy()
        self.tick = 0
        self.contact_seen = False  # any contact since the caller last cleared it
        c = self.config
        self.wind_on = c.wind
        self.wind = medium.OrnsteinUhlenbeck.create(c.wind_mean_mps, c.wind_sigma_mps, c.wind_tau_s)
        self.current = np.asarray(c.current_mps, dtype=float)
        self.nav = NavSensors(self.noise, c.control_hz, self.water_z, self.rng) if c.nav_sensors else None
        self.measurements: list[Measurement] = []
        self.thrust_n = np.zeros(4)
        self.rotor_torque_eq_n = np.zeros(4)
        self.buoyancy_n = np.zeros(3)
        self.buoyancy_torque_nm = np.zeros(3)
        self.submerged_fraction = 0.0
        self.rotor_water = np.zeros(4)
        self._frozen = None
        self._update_medium(step_wind=False, conserve=False)

    def set_wind(self, mean_mps, sigma_mps: float, tau_s: float) -> None:
        """Turn on OU wind for this episode (after reset): gusts around mean_mps (world)."""
        self.wind_on = True
        self.wind = medium.OrnsteinUhlenbeck.create(mean_mps, sigma_mps, tau_s)

    @property
    def time_s(self) -> float:
        return float(self.d.time)

    def set_controller(self, controller: Controller | None) -> None:
        """The inner-loop hook, called every control tick with the true state and time."""
        self._controller = controller

    def set_rotor_command(self, rotor_speed_radps) -> None:
        """Direct rotor speed commands (rad/s, signed); held until changed. A non-finite or
        misshaped command is refused (ValueError) and the held command is kept."""
        self.rotor_cmd_radps = _finite_vector("rotor command rotor_speed_radps", rotor_speed_radps, 4)

    def freeze(self, on: bool = True) -> None:
        """Hold the vehicle at its current pose (the spawn hold before arming in SITL)."""
        self._frozen = self.d.qpos.copy() if on else None

    # -- stepping ------------------------------------------------------------------------
    def step(self, duration_s: float) -> None:
        n = duration_s / self.dt_ctrl_s
        if n < 0.5 or abs(n - round(n)) > 1e-6:
            raise ValueError(
                f"step duration {duration_s} s must be a whole number of control periods "
                f"({self.dt_ctrl_s} s)"
            )
        if self._fast is not None:
            self._fast_ticks(int(round(n)))
            return
        for _ in range(int(round(n))):
            self._tick()

    def _tick(self) -> None:
        d = self.d
        if self._controller is not None:
            cmd = self._controller(self.state(), float(d.time))
            self.rotor_cmd_radps = _finite_vector("controller rotor_speed_radps", cmd.rotor_speed_radps, 4)
        self._apply_rotors()
        self._apply_wrench()
        v0 = d.qvel[0:3].copy()
        mujoco.mj_step(self.m, d, nstep=self.n_sub)
        if d.ncon:
            self.contact_seen = True
        if self._frozen is not None:
            d.qpos[:] = self._frozen
            d.qvel[:] = 0.0
            d.qacc[:] = 0.0
            mujoco.mj_kinematics(self.m, d)
        self.tick += 1
        self._update_medium()
        if self.nav is not None:
            self.measurements.extend(
                self.nav.sample(self.tick, float(d.time), d.qpos[0:3], d.qpos[3:7],
                                self._rot.reshape(3, 3), d.qvel[3:6], (d.qvel[0:3] - v0) / self.dt_ctrl_s)
            )

    def _apply_rotors(self) -> None:
        p = self.p
        wet = self.rotor_water
        rho = medium.rotor_density(wet)
        lo, hi = medium.rotor_speed_limits(p, rho, wet)
        w_cmd = np.clip(self.rotor_cmd_radps, lo, hi)
        # The ESC limits the motor torque: a rotor faster than its medium's limit is braked to
        # it by the load within a few ms (the limit itself varies smoothly with depth).
        w0 = np.clip(self.rotor_speed_radps, lo, hi)
        self.rotor_speed_radps, mean_w2, mean_w = medium.motor_step(
            p, w0, w_cmd, self.dt_ctrl_s, medium.motor_load_scale(rho)
        )
        # the propeller with inflow (advance ratio) and its astern loss, medium.rotor_thrust
        d = self.d
        v_ax = medium.rotor_axial_inflow(self._rot.reshape(3, 3), d.qvel[0:3], d.qvel[3:6],
                                         self.wind.state, self.current, self._rotor_pos_b, wet)
        self.thrust_n, self.rotor_torque_eq_n = medium.rotor_thrust(p, rho, mean_w2, mean_w, v_ax)
        d.ctrl[:] = self.thrust_n

    @property
    def rotor_torque_nm(self) -> np.ndarray:
        """Each rotor's reaction torque magnitude (N m, signed as its thrust): k_m K_Q-scaled."""
        return self.p.moment_constant_m * self.rotor_torque_eq_n

    def _apply_wrench(self) -> None:
        """Buoyancy, drag, wind, current and added mass for this tick, into xfrc_applied."""
        d = self.d
        f, t = medium.tick_wrench(
            self.p, self.submerged_fraction, self._rot.reshape(3, 3), d.qvel[0:3], d.qvel[3:6],
            self.wind.state, self.current, self.thrust_n, self._rotor_pos_b, self.buoyancy_n,
            self.buoyancy_torque_nm, self.dt_ctrl_s, self.rotor_torque_eq_n,
        )
        d.xfrc_applied[self.body_id, 0:3] = f
        d.xfrc_applied[self.body_id, 3:6] = t

    def _update_medium(self, step_wind: bool = True, conserve: bool = True) -> None:
        """Medium state for the coming tick, from the current pose and velocity."""
        d, p = self.d, self.p
        pos = d.qpos[0:3]
        mujoco.mju_quat2Mat(self._rot, d.qpos[3:7])
        R = self._rot.reshape(3, 3)
        frac, centroid = medium.submersion(self._grid, pos, R, self.water_z)
        if conserve and frac > self.submerged_fraction:
            v, w = medium.entry_velocity(p, self.submerged_fraction, frac, R, d.qvel[0:3],
                                         d.qvel[3:6], self.current)
            d.qvel[0:3] = v
            d.qvel[3:6] = w
        self.submerged_fraction = frac
        hub_z = pos[2] + R[2] @ self._rotor_pos_b
        wet = medium.rotor_immersion(hub_z, self.water_z, p.rotor_radius_m)
        if conserve:
            self.rotor_speed_radps = medium.immersed_rotor_speed(self.rotor_speed_radps, self.rotor_water, wet)
        self.rotor_water = wet
        if self.wind_on and step_wind:
            self.wind.step(self.dt_ctrl_s, self._wind_rng)
        fb, tb = medium.buoyancy_wrench(p, frac, centroid, pos, R)
        self.buoyancy_n = fb
        self.buoyancy_torque_nm = tb

    # -- the C kernel (sim.fast): the same ticks as _tick ---------------------------------
    def _fast_pack(self) -> np.ndarray:
        st = self._fast.state
        S = fast.STATE
        st[S["rotor_speed"]] = self.rotor_speed_radps
        st[S["rotor_cmd"]] = self.rotor_cmd_radps
        st[S["frac"]] = self.submerged_fraction
        st[S["rotor_water"]] = self.rotor_water
        w = self.wind
        on = bool(self.wind_on)
        st[S["wind_on"]] = 1.0 if on else 0.0
        st[S["wind_mean"]] = w.mean
        st[S["wind"]] = w.state
        if on:
            st[S["wind_e"]], st[S["wind_noise"]] = fast.ou_factors(self.dt_ctrl_s, w.sigma, w.tau_s)
        st[S["current"]] = self.current
        if self._frozen is not None:
            st[S["frozen"]] = 1.0
            st[S["frozen_qpos"]] = self._frozen
        else:
            st[S["frozen"]] = 0.0
        st[S["contact"]] = 0.0
        st[S["buoyancy"]] = self.buoyancy_n
        st[S["buoyancy_torque"]] = self.buoyancy_torque_nm
        st[S["rot"]] = self._rot
        return st

    def _fast_unpack(self, st: np.ndarray, ticks: int) -> None:
        c = st.copy()  # one copy; each attribute a view of its own slice of it
        self.rotor_speed_radps = c[_S_ROTOR_SPEED]
        self.rotor_cmd_radps = c[_S_ROTOR_CMD]
        self.thrust_n = c[_S_THRUST]
        self.rotor_torque_eq_n = c[_S_TORQUE_EQ]
        self.buoyancy_n = c[_S_BUOYANCY]
        self.buoyancy_torque_nm = c[_S_BUOYANCY_T]
        self.submerged_fraction = float(c[_S_FRAC])
        self.rotor_water = c[_S_ROTOR_WATER]
        self._rot[:] = c[_S_ROT]
        if self.wind_on:
            self.wind.state = c[_S_WIND]
        if c[_S_CONTACT]:
            self.contact_seen = True
        self.tick += ticks

    def _fast_nav(self, rec: np.ndarray, first_tick: int) -> None:
        if type(self.nav) is NavSensors:  # the batch form of NavSensors.sample
            self.measurements.extend(fast_nav.sample_batch(self.nav, rec, first_tick))
            return
        R = fast.REC
        sample, out = self.nav.sample, self.measurements
        for i, r in enumerate(rec):
            out.extend(sample(first_tick + i + 1, float(r[0]), r[R["qpos"]][0:3], r[R["qpos"]][3:7],
                              r[R["rot"]].reshape(3, 3), r[R["omega"]], r[R["acc"]]))

    def _fast_ticks(self, n: int) -> None:
        k = self._fast
        hook = self._controller
        binding = None
        if isinstance(hook, fast_hook.ControllerHook):
            binding = hook.bind(self.state())
        if hook is not None and binding is None:  # a Python inner loop: one tick per call
            for _ in range(n):
                cmd = hook(self.state(), float(self.d.time))
                self.rotor_cmd_radps = _finite_vector("controller rotor_speed_radps",
                                                      cmd.rotor_speed_radps, 4)
                self._fast_run(k, 1, None)
            return
        self._fast_run(k, n, binding, hook)

    def _fast_run(self, k: fast.FastKernel, n: int, binding, hook=None) -> None:
        st = self._fast_pack()
        normals = self._wind_rng.standard_normal((n, 3)) if self.wind_on else None
        rec = np.empty((n, fast.REC_SIZE)) if self.nav is not None else None
        first = self.tick
        done = k.run(n, binding, normals, rec)
        if binding is not None:
            hook.unbind(binding, done)
        self._fast_unpack(st, done)
        if rec is not None:
            self._fast_nav(rec[:done], first)
        if done != n:  # as GeometricController.update raises it on the Python path
            from controllers.native import KernelError

            raise KernelError("huauv_ctrl_step returned an error")

    # -- reading -------------------------------------------------------------------------
    def state(self) -> VehicleState:
        d = self.d
        return VehicleState(
            position_m=d.qpos[0:3].copy(),
            velocity_mps=d.qvel[0:3].copy(),
            quat_wxyz=d.qpos[3:7].copy(),
            angular_velocity_radps=d.qvel[3:6].copy(),
            submerged_fraction=self.submerged_fraction,
            rotor_in_water=tuple(bool(w > 0.5) for w in self.rotor_water),  # type: ignore[arg-type]
            rotor_wet_fraction=tuple(float(w) for w in self.rotor_water),  # type: ignore[arg-type]
        )

    def rotation(self) -> np.ndarray:
        """Body-to-world rotation matrix of the current pose."""
        return self._rot.reshape(3, 3).copy()

    def in_contact(self) -> bool:
        return self.d.ncon > 0

    def out_of_tank(self) -> bool:
        t = self.scenario.tank
        hx, hy = t.half_xy
        x, y, z = self.d.qpos[0:3]
        return abs(x) > hx or abs(y) > hy or z < t.floor_z or z > t.top_z

    def underwater(self) -> bool:
        return self.submerged_fraction >= 0.5

    def drain_measurements(self) -> list[Measurement]:
        out, self.measurements = self.measurements, []
        return out

    def lidar_scan(self, full: bool = True) -> np.ndarray:
        mujoco.mj_kinematics(self.m, self.d)
        return self.ranges.lidar(self.d, self.rng, full)

    def sonar_scan(self, full: bool = True, image: bool = False):
        mujoco.mj_kinematics(self.m, self.d)
        return self.ranges.sonar(self.d, self.rng, full, image)

    def obs_ranges(self) -> tuple[np.ndarray, str]:
        """The observation's 20 ranges (m): LIDAR in air, sonar underwater, by where the vehicle
        centre is. No return reads the LIDAR's max range (10 m) for both."""
        max_r = self.noise.ranges.lidar_max_range_m
        if self._fast_ranges is not None:  # the same scan and reduction in one C call
            mujoco.mj_kinematics(self.m, self.d)
            kind = "lidar" if self.d.qpos[2] >= self.water_z else "sonar"
            return self._fast_ranges.scan(kind, self.d, self.rng), kind
        if self.d.qpos[2] >= self.water_z:
            return reduce_to_obs(self.lidar_scan(full=False), max_r), "lidar"
        return reduce_to_obs(self.sonar_scan(full=False), max_r), "sonar"

    def check_warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far (name -> count), empty when clean."""
        return {
            mujoco.mjtWarning(i).name: int(w.number)
            for i, w in enumerate(self.d.warning)
            if w.number > 0
        }
