"""Property tests: over random states and setpoints the controller's outputs are finite and
inside each rotor's limits in the medium it is in; invalid inputs are refused, never raised."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.gains import InputLimits
from controllers.geometric import GeometricController
from controllers.params import DEFAULT_VEHICLE, RHO_AIR_KGPM3, RHO_WATER_KGPM3
from controllers.types import VehicleState, VelocitySetpoint

_YAW_RATE_MAX = InputLimits().max_setpoint_yaw_rate_radps  # what update() accepts

CTRL = GeometricController()
P = DEFAULT_VEHICLE
W_MAX = {False: P.max_rotor_speed(RHO_AIR_KGPM3), True: P.max_rotor_speed(RHO_WATER_KGPM3)}
W_MIN = {False: P.min_rotor_speed(RHO_AIR_KGPM3), True: P.min_rotor_speed(RHO_WATER_KGPM3)}
SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def fl(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def vec(n, lo, hi):
    return st.lists(fl(lo, hi), min_size=n, max_size=n).map(np.array)


quats = vec(4, -1, 1).filter(lambda q: np.linalg.norm(q) > 0.1).map(lambda q: q / np.linalg.norm(q))
states = st.builds(
    VehicleState,
    position_m=vec(3, -50, 50),
    velocity_mps=vec(3, -8, 8),
    quat_wxyz=quats,  # any attitude, upside down included
    angular_velocity_radps=vec(3, -15, 15),
    submerged_fraction=st.one_of(st.just(0.0), st.just(1.0), fl(0, 1)),
    rotor_in_water=st.tuples(*[st.booleans()] * 4),
)
axis = st.one_of(fl(-3, 3), st.just(float("nan")))
setpoints = st.builds(
    VelocitySetpoint,
    velocity_mps=st.tuples(axis, axis, axis).map(np.array),
    yaw_rate_radps=st.one_of(st.just(float("nan")), fl(-_YAW_RATE_MAX, _YAW_RATE_MAX)),
    yaw_rad=st.one_of(st.just(float("nan")), fl(-50, 50)),
)
dts = fl(1e-4, 0.1)


def assert_within_limits(cmd, state):
    w = cmd.rotor_speed_radps
    assert w.shape == (4,) and np.isfinite(w).all()
    for wi, wet in zip(w, state.rotor_in_water, strict=True):
        assert W_MIN[wet] - 1e-9 <= wi <= W_MAX[wet] + 1e-9, (wi, wet)


@SETTINGS
@given(seq=st.lists(st.tuples(states, setpoints, dts), min_size=1, max_size=6))
def test_outputs_finite_and_within_rotor_limits(seq):
    CTRL.reset()
    for state, sp, dt in seq:
        cmd, status = CTRL.update(state, sp, dt)
        assert status.valid, status.reason
        assert_within_limits(cmd, state)
        assert np.isfinite(status.diag).all()
        assert 0.0 <= status.yaw_scale <= 1.0 and 0.0 <= status.roll_pitch_scale <= 1.0
        # The achieved wrench is what the rotor thrusts give, never more than the limits allow.
        assert abs(status.wrench_achieved[0]) <= 4 * P.max_thrust_per_rotor_n + 1e-9


bad_number = st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e12])
fields_ = st.sampled_from(["position_m", "velocity_mps", "quat_wxyz", "angular_velocity_radps",
                           "submerged_fraction", "setpoint", "yaw_rate", "dt"])


@SETTINGS
@given(state=states, sp=setpoints, dt=dts, field=fields_, bad=bad_number,
       idx=st.integers(0, 3))
def test_any_corrupted_input_is_refused_not_raised(state, sp, dt, field, bad, idx):
    CTRL.reset()
    good_cmd, ok = CTRL.update(state, sp, dt)
    assert ok.valid
    if field in ("position_m", "velocity_mps", "quat_wxyz", "angular_velocity_radps"):
        arr = getattr(state, field).copy()
        arr[idx % arr.size] = bad
        state = VehicleState(**{**state.__dict__, field: arr})
    elif field == "submerged_fraction":
        state = VehicleState(**{**state.__dict__, field: bad})
    elif field == "setpoint":
        v = sp.velocity_mps.copy()
        if math.isnan(bad):
            bad = float("inf")  # NaN is "hold" in a velocity setpoint, a valid input
        v[idx % 3] = bad
        sp = VelocitySetpoint(v, sp.yaw_rate_radps, sp.yaw_rad)
    elif field == "yaw_rate":
        if math.isnan(bad):
            bad = float("inf")
        sp = VelocitySetpoint(sp.velocity_mps, bad, float("nan"))
    else:
        dt = bad
    cmd, status = CTRL.update(state, sp, dt)
    assert not status.valid and status.reason
    np.testing.assert_array_equal(cmd.rotor_speed_radps, good_cmd.rotor_speed_radps)
