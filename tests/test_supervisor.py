"""The supervisor's pure logic: each check switches policy -> bba on the step it fires, the way
back needs `recover_s` of clear steps (hysteresis bands included), the lost-link failsafe holds
and then surfaces by dead reckoning, a repeatedly faulty policy is latched off; parameters carry
units and bounds; and, for random input sequences, the invariants hold (hypothesis)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from huauv_stack.companion.bba import BBA, NavContext
from huauv_stack.companion.supervisor import (
    FAULT_KINDS,
    HOLD_ACTION,
    FaultyPolicy,
    Health,
    Mode,
    SupervisedPolicy,
    Supervisor,
    SupervisorParams,
    surface_action,
)

P = SupervisorParams()
ONE_STEP = SupervisorParams(imminent_window_s=0.0)  # collision_imminent's speed before session 13
GOOD = np.array([0.2, -0.1, 0.3], np.float32)
RECOVER_STEPS = round(P.recover_s / 0.2)  # 10 intervals of 0.2 s after the first clear step


def cov(sigma: float) -> np.ndarray:
    return np.eye(3) * sigma**2 / 3.0  # sqrt(trace) = sigma


def h(action=GOOD, sigma=0.1, rng=3.0, age=0.0, alt=1.0, latency=0.001, dt=0.2, error="", asked=True, sensor=""):
    return Health(dt, action, error, latency, cov(sigma), rng, age, alt, asked, sensor)


def modes(sup, healths):
    return [str(sup.step(x).mode) for x in healths]


# -- parameters ------------------------------------------------------------------------------


def test_params_have_units_bounds_and_are_validated():
    table = SupervisorParams.describe()
    assert {r["name"] for r in table} == {f.name for f in dataclasses.fields(SupervisorParams)}
    for r in table:
        assert r["unit"] and r["doc"] and r["min"] <= r["default"] <= r["max"], r
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.recover_s = 1.0
    for name, bad in (("policy_deadline_s", 0.5), ("collision_range_m", 0.3), ("recover_s", math.nan),
                      ("max_policy_faults", 2.5), ("lost_hold_s", -1.0)):
        with pytest.raises(ValueError, match=name):
            dataclasses.replace(P, **{name: bad})
    with pytest.raises(ValueError, match="collision_range_m"):
        SupervisorParams(collision_range_m=1.2, collision_clear_m=1.0)
    with pytest.raises(ValueError, match="link_stale_s"):
        SupervisorParams(link_stale_s=2.0, link_lost_s=1.5)
    q = P.with_overrides(["recover_s=4", "max_policy_faults=5"])
    assert q.recover_s == 4.0 and q.max_policy_faults == 5 and P.recover_s == 2.0
    for bad in (["nope=1"], ["recover_s"], ["recover_s=fast"], ["max_policy_faults=1.5"]):
        with pytest.raises(ValueError, match="SupervisorParams"):
            P.with_overrides(bad)


# -- each check ------------------------------------------------------------------------------


@pytest.mark.parametrize("action,error,what", [
    (np.array([np.nan, 0, 0]), "", "not finite"),
    (np.array([0.0, np.inf, 0]), "", "not finite"),
    (np.zeros(4), "", "shape (4,)"),
    (np.array([0.0, 1.5, 0.0]), "", "outside [-1, 1]"),
    (None, "RuntimeError: boom", "RuntimeError: boom"),
    ("abc", "", "not numbers"),
])
def test_invalid_output_switches_to_bba_on_that_step(action, error, what):
    sup = Supervisor()
    assert modes(sup, [h(), h(), h()]) == ["policy"] * 3
    d = sup.step(h(action=action, error=error))
    assert d.mode == Mode.BBA and d.action is None
    assert d.faults[0].startswith("policy_invalid") and what in d.faults[0]
    assert sup.switches[-1].step == 3 and sup.switches[-1].t_s == pytest.approx(0.6)
    assert sup.policy_faults == 1


def test_valid_output_is_clipped_and_passed_through():
    sup = Supervisor()
    d = sup.step(h(action=np.array([1.0 + 5e-7, -1.0, 0.5])))
    assert d.mode == Mode.POLICY and np.array_equal(d.action, np.array([1.0, -1.0, 0.5], np.float32))


def test_late_output_then_recovery_after_recover_s():
    sup = Supervisor()
    seq = [h()] * 5 + [h(latency=0.15)] + [h()] * (RECOVER_STEPS + 1)
    got = modes(sup, seq)
    assert got[:5] == ["policy"] * 5
    assert got[5 : 5 + RECOVER_STEPS + 1] == ["bba"] * (RECOVER_STEPS + 1)  # first clear step + 10 more
    assert got[-1] == "policy"
    s = sup.switches
    assert [(x.step, x.from_mode, x.to_mode) for x in s] == [(5, "policy", "bba"), (16, "bba", "policy")]
    assert s[0].reasons[0] == "policy_late: 150 ms > 100 ms"
    assert s[1].t_s - s[0].t_s == pytest.approx(P.recover_s + 0.2)


def test_uncertainty_with_hysteresis():
    sup = Supervisor()
    seq = [h(sigma=0.3), h(sigma=1.2)] + [h(sigma=0.7)] * 20 + [h(sigma=0.4)] * (RECOVER_STEPS + 1)
    got = modes(sup, seq)
    assert got[0] == "policy" and got[1] == "bba"
    assert got[2:22] == ["bba"] * 20  # 0.7 m: no fault, but not clear (clear below 0.5 m)
    assert got[22:-1] == ["bba"] * RECOVER_STEPS and got[-1] == "policy"
    assert sup.switches[0].reasons[0] == "uncertainty: position sigma 1.20 m > 1 m"
    assert sup.fault_steps == {"uncertainty": 1}
    sup.reset()
    d = sup.step(Health(0.2, GOOD, position_cov=np.full((3, 3), np.nan)))
    assert d.mode == Mode.BBA and d.faults == ("uncertainty: position covariance not finite",)


def test_collision_floor_fires_whatever_the_motion():
    sup = Supervisor()
    d = sup.step(h(rng=0.55))  # the first step: no closing speed known yet
    assert d.mode == Mode.BBA and d.faults == ("collision_imminent: closest range 0.550 m < 0.6 m",)


def test_passing_an_obstacle_inside_the_collision_range_without_closing_in_is_no_fault():
    sup = Supervisor()
    # a wall passed at 0.7 m for 6 s, 2 cm of range noise: the way the BBA passes (corridor 0.65 m)
    noise = np.random.default_rng(0).normal(0.0, 0.02, 30)
    assert modes(sup, [h(rng=0.7 + e) for e in noise]) == ["policy"] * 30
    assert abs(sup.closing_mps) < 0.15


# the hand-back over a 2 s window at 0.6 m (not the default: docs/supervisor.md)
WINDOW = SupervisorParams(handback_window_s=2.0, handback_range_m=0.6)
APPROACH = (1.2, 1.1, 1.0, 0.9, 0.8, 0.7)  # 0.5 m/s towards a wall: 0.1 m per 0.2 s step


def test_closing_in_fires_on_the_time_to_collision():
    sup = Supervisor(ONE_STEP)
    # the smoothed closing speed after k steps is 0.5 (1 - 0.5^k) m/s: 0.25, 0.375, 0.44, 0.47, 0.48
    got = modes(sup, [h(rng=r) for r in APPROACH])
    assert got == ["policy"] * 5 + ["bba"]  # at 0.8 m not yet inside the range
    assert sup.closing_mps == pytest.approx(0.5 * (1 - 0.5**5))
    # (0.7 - 0.5) / 0.484 = 0.41 s < 1.5 s
    assert sup.switches[0].reasons[0] == ("collision_imminent: closest range 0.700 m closing at 0.48 m/s, "
                                          "0.4 s from 0.5 m < 1.5 s")
    # the default fits the speed over imminent_window_s once the ranges span 1 s (5 steps):
    # the same step, at the approach's own 0.5 m/s, (0.7 - 0.5) / 0.5 = 0.4 s
    fitted = Supervisor()
    assert modes(fitted, [h(rng=r) for r in APPROACH]) == got
    assert fitted.switches[0].reasons[0] == ("collision_imminent: closest range 0.700 m closing at 0.50 m/s, "
                                             "0.4 s from 0.5 m < 1.5 s")
    # a creep at 0.05 m/s reaches the floor first: at 0.62 m it is 2.4 s from 0.5 m
    slow = Supervisor()
    creep = [h(rng=0.79 - 0.01 * k) for k in range(25)]  # 0.79 ... 0.55 m
    first = modes(slow, creep).index("bba")
    assert creep[first].min_range_m == pytest.approx(0.59)
    assert slow.switches[0].reasons[0] == "collision_imminent: closest range 0.590 m < 0.6 m"


def test_the_hand_over_window_reads_range_noise_as_still_and_still_sees_an_approach():
    """imminent_window_s 2: collision_imminent's closing speed fitted over 2 s, once the ranges
    span 1 s. Beside a wall at 0.66 m with the sensor's 2 cm of noise, the smoothed one-step
    speed flags steps of every run; the fit flags none after its first second. An approach at
    0.5 m/s is caught at the same step as by the one-step rule: the first inside collision_range_m."""
    fitted = SupervisorParams(imminent_window_s=2.0)
    assert fitted == P  # the default since session 13
    for seed in range(5):
        noise = np.clip(np.random.default_rng(seed).normal(0.0, 0.02, 100), -0.055, 0.1)  # above the floor
        flagged = {}
        for params in (ONE_STEP, fitted):
            sup = Supervisor(params)
            faults = [sup.step(h(rng=0.66 + e)).faults for e in noise]
            flagged[params.imminent_window_s] = [k for k, f in enumerate(faults) if k >= 5 and f]
        assert len(flagged[0.0]) >= 3 and flagged[2.0] == [], (seed, flagged)
    approach = [h(rng=r) for r in (1.5, 1.4, 1.3, 1.2, 1.1, 1.0, 0.9, 0.8, 0.7)]
    assert modes(Supervisor(fitted), approach) == modes(Supervisor(ONE_STEP), approach) == ["policy"] * 8 + ["bba"]


def test_a_range_jump_at_the_sensor_switch_is_not_motion():
    # diving: the lidar's 1.44 m, then the forward sonar's 0.75 m on the next step
    sup = Supervisor()
    got = modes(sup, [h(rng=1.44, sensor="lidar"), h(rng=0.75, sensor="sonar"), h(rng=0.75, sensor="sonar")])
    assert got == ["policy"] * 3 and sup.closing_mps == 0.0
    # the same jump on one sensor: an obstacle turned into view, read as 3.45 m/s of approach
    same = Supervisor()
    assert modes(same, [h(rng=1.44, sensor="sonar"), h(rng=0.75, sensor="sonar")]) == ["policy", "bba"]
    assert same.closing_mps == pytest.approx(0.5 * (1.44 - 0.75) / 0.2)


def test_collision_hand_back_needs_room_for_recover_s():
    one_step = ONE_STEP  # the one-step closing speed, 0.8 m
    # backing off to 0.9 m and staying after an approach at 0.5 m/s
    for params, wait in ((one_step, 0), (WINDOW, 4)):
        sup = Supervisor(params)
        modes(sup, [h(rng=r) for r in APPROACH])
        assert sup.mode == Mode.BBA
        got = modes(sup, [h(rng=0.9)] * (RECOVER_STEPS + wait + 1))
        assert got == ["bba"] * (RECOVER_STEPS + wait) + ["policy"]
    # the window rule waits 4 steps more: the approach is still in its 2 s, and the least-squares
    # fall over it must first drop to (0.9 - 0.5) m / (2 x 1.5 s) = 0.133 m/s
    sup = Supervisor(WINDOW)
    modes(sup, [h(rng=r) for r in APPROACH] + [h(rng=0.9)] * 4)
    assert sup.window_closing_mps() > 0.4 / 3.0
    sup.step(h(rng=0.9))
    assert 0.0 < sup.window_closing_mps() <= 0.4 / 3.0

    # inside collision_clear_m, closing in at 2.1 s from 0.5 m is no fault (> 1.5 s) but no room
    # either (< twice 1.5 s): the clear run starts again after it. The window rule waits 3 steps
    # more: the floor fault's 0.55 m (under handback_range_m) is in its 2 s until step 10
    for params, wait in ((one_step, 0), (WINDOW, 3)):
        sup = Supervisor(params)
        modes(sup, [h(rng=0.55)])
        seq = [h(rng=0.9)] * 5 + [h(rng=0.86), h(rng=0.82)] + [h(rng=0.82)] * (RECOVER_STEPS + wait + 1)
        ds = [sup.step(x) for x in seq]
        assert not any(d.faults for d in ds)
        assert sup.closing_mps < 0.1  # still at 0.82 m: the closing speed decays
        assert [str(d.mode) for d in ds] == ["bba"] * (7 + RECOVER_STEPS + wait) + ["policy"]


def test_hand_back_beside_a_wall_the_bba_follows():
    # after a floor fault the BBA follows a wall at 0.65 m (its corridor), 2 cm of range noise:
    # the one-step closing speed reads the noise as motion (about 0.1 m/s, 1.5 s from 0.5 m)
    # and never hands back; over the 2 s window the wall is still, so the policy flies again once
    # the 0.55 m has left the window (11 steps) and every check has been clear for recover_s
    noise = np.random.default_rng(0).normal(0.0, 0.02, 60)
    seq = [h(rng=0.55)] + [h(rng=0.65 + e) for e in noise]
    window = Supervisor(WINDOW)
    got = modes(window, seq)
    assert got.index("policy") == 11 + RECOVER_STEPS
    assert abs(window.window_closing_mps()) < 0.03
    one_step = Supervisor()
    assert "policy" not in modes(one_step, seq)
    # and not where the wall is closer than handback_range_m: the BBA keeps flying
    close = Supervisor(WINDOW)
    assert "policy" not in modes(close, [h(rng=0.55)] + [h(rng=0.59 + 0.3 * e) for e in noise])


def test_distance_alone_is_the_rule_before_with_ttc_0():
    old = SupervisorParams(collision_floor_m=0.8, collision_ttc_s=0.0)
    sup = Supervisor(old)
    seq = [h(rng=2.0), h(rng=0.65)] + [h(rng=1.0)] * 20 + [h(rng=1.2)] * (RECOVER_STEPS + 1)
    got = modes(sup, seq)
    assert got[:2] == ["policy", "bba"] and got[2:-1] == ["bba"] * (20 + RECOVER_STEPS) and got[-1] == "policy"
    assert sup.switches[0].reasons[0] == "collision_imminent: closest range 0.650 m < 0.8 m"
    assert sup.step(h(rng=0.9)).mode == Mode.POLICY  # inside the band: no fault, no switch


def test_stale_link_goes_to_bba():
    sup = Supervisor()
    d = sup.step(h(age=0.8))
    assert d.mode == Mode.BBA and d.faults == ("link_stale: telemetry 0.80 s old > 0.6 s",)


def test_lost_link_holds_then_surfaces_by_dead_reckoning_then_recovers():
    sup = Supervisor()
    # flying down at 0.25 m/s at -1.0 m when the telemetry stops
    sup.step(h(alt=-1.0))
    sup.commanded(np.array([0.0, -1.0, 0.0]))  # what went out: vertical -0.25 m/s
    age, out = 1.6, []
    d = sup.step(Health(age, link_age_s=age, policy_asked=False))  # the first failsafe tick, 1.6 s later
    out.append(d)
    assert d.mode == Mode.HOLD and np.array_equal(d.action, HOLD_ACTION)
    assert np.array_equal(HOLD_ACTION, [-1.0, 0.0, 0.0])  # forward 0, vertical 0, yaw change 0
    assert "last height -1.40 m" in sup.switches[-1].reasons[1]  # -1.0 - 0.25 * 1.6
    for _ in range(60):
        age += 0.2
        out.append(sup.step(Health(0.2, link_age_s=age, policy_asked=False)))
    m = [str(d.mode) for d in out]
    n_hold = round(P.lost_hold_s / 0.2)
    assert m[: n_hold] == ["hold"] * n_hold and m[n_hold] == "surface"
    climb = round((P.surface_altitude_m + 1.4) / (P.surface_climb_mps * 0.2))  # 38 ticks of 0.05 m
    assert m[n_hold : n_hold + climb] == ["surface"] * climb and m[n_hold + climb] == "hold"
    assert np.array_equal(out[n_hold].action, surface_action(0.25)) and out[n_hold].action[1] == 1.0
    assert set(m[n_hold + climb :]) == {"hold"}
    assert [s.to_mode for s in sup.switches] == ["hold", "surface", "hold"]
    assert "surfaced" in sup.switches[-1].reasons[0]
    # the link comes back: the BBA first, the policy after recover_s clear
    got = modes(sup, [h()] * (RECOVER_STEPS + 1))  # the restored step is the first clear one
    assert got[:-1] == ["bba"] * RECOVER_STEPS and got[-1] == "policy"
    assert sup.switches[3].reasons[0].startswith("link restored after")


def test_lost_link_in_air_only_holds():
    sup = Supervisor()
    sup.step(h(alt=2.0))
    got = [str(sup.step(Health(0.2, link_age_s=1.6 + 0.2 * k, policy_asked=False)).mode) for k in range(50)]
    assert set(got) == {"hold"}


def test_policy_latched_off_after_max_faults():
    sup = Supervisor()
    for k in range(P.max_policy_faults):
        assert sup.step(h(action=np.full(3, np.nan))).mode == Mode.BBA
        modes(sup, [h()] * (RECOVER_STEPS + 1))
        assert (sup.mode == Mode.POLICY) == (k < P.max_policy_faults - 1)
    assert sup.latched and sup.policy_faults == 3
    assert set(modes(sup, [h()] * 50)) == {"bba"}
    assert "latched off after 3 faults" in sup.notes[0] and sup.summary()["policy_latched"] is True


STALL = SupervisorParams(progress_window_s=10.0)


def test_no_progress_hands_over_after_the_window_and_back_once_the_target_comes_nearer():
    sup = Supervisor(STALL)
    at = [dataclasses.replace(h(), target_m=4.0 - 0.01 * k) for k in range(30)]  # 0.3 m nearer: a record
    still = [dataclasses.replace(h(), target_m=3.71)] * 60  # 12 s: hovering 0.29 m nearer than the start
    got = modes(sup, at + still)
    record_s = 25 * 0.2  # step 25 (3.75 m) is the first 0.25 m nearer than 4.0 m
    first_bba = next(k for k, m in enumerate(got) if m == "bba")
    assert got[:first_bba] == ["policy"] * first_bba and set(got[first_bba:]) == {"bba"}
    assert first_bba * 0.2 == pytest.approx(record_s + STALL.progress_window_s + 0.2)  # the first step past 10 s
    assert sup.switches[0].reasons[0] == ("no_progress: target 3.71 m away, not 0.25 m nearer than 3.75 m "
                                          "for 10.2 s > 10 s")
    assert sup.policy_faults == 1 and sup.nearest_target_m == pytest.approx(3.75)
    # the BBA brings the target 0.25 m nearer: the fault clears, and recover_s later the policy flies
    closer = [dataclasses.replace(h(), target_m=3.71 - 0.05 * (k + 1)) for k in range(5 + RECOVER_STEPS)]
    back = modes(sup, closer)
    assert back[:4] == ["bba"] * 4  # 3.66 .. 3.51 m: not yet 0.25 m nearer than 3.75 m
    assert back[4 : 4 + RECOVER_STEPS] == ["bba"] * RECOVER_STEPS and back[-1] == "policy"


def test_no_progress_is_off_by_default_and_a_lost_link_stops_its_clock():
    hover = [dataclasses.replace(h(), target_m=3.0)] * 500  # the demo's time-out: a whole mission on the spot
    assert set(modes(Supervisor(), hover)) == {"policy"}
    sup = Supervisor(STALL)
    modes(sup, hover[:40])  # 7.8 s without progress
    for k in range(40):  # 8 s of silence: holding, and surfacing, are not a stall
        sup.step(Health(0.2, link_age_s=1.6 + 0.2 * k, altitude_m=-1.0, policy_asked=False))
    got = modes(sup, hover[:60])  # the link is back: the BBA, then the policy, which still hovers
    # 15.8 s without progress in all, but the clock ran only from the link's return: 10 s later
    # (the first step past it, step 50) the BBA takes over
    assert got[:RECOVER_STEPS] == ["bba"] * RECOVER_STEPS
    assert got[RECOVER_STEPS:50] == ["policy"] * (50 - RECOVER_STEPS) and set(got[50:]) == {"bba"}
    assert sup.switches[-1].reasons[0].startswith("no_progress") and sup.switches[-1].step == 40 + 50


def test_a_policy_that_stalls_max_policy_faults_times_is_latched_off():
    sup = Supervisor(STALL)
    d = 5.0
    for k in range(P.max_policy_faults):
        modes(sup, [dataclasses.replace(h(), target_m=d)] * 52)  # > 10 s still: handed over
        assert sup.mode == Mode.BBA and sup.policy_faults == k + 1
        d -= 0.3
        modes(sup, [dataclasses.replace(h(), target_m=d)] * (RECOVER_STEPS + 1))  # the BBA makes headway
    assert sup.latched and sup.mode == Mode.BBA and "latched off after 3 faults" in sup.notes[0]


def test_without_a_policy_the_bba_flies_and_the_failsafe_still_applies():
    sup = Supervisor(have_policy=False)
    assert set(modes(sup, [h(action=None)] * 30)) == {"bba"} and not sup.switches
    assert sup.step(Health(1.6, link_age_s=1.6, altitude_m=1.0, policy_asked=False)).mode == Mode.HOLD


# -- invariants over random sequences --------------------------------------------------------

_action = st.one_of(
    st.none(),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3).map(np.array),
    st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=4).map(np.array),
)
_health = st.builds(
    Health,
    dt_s=st.sampled_from([0.05, 0.2, 0.2, 0.2, 1.0]),
    action=_action,
    latency_s=st.sampled_from([0.0, 0.001, 0.05, 0.15]),
    position_cov=st.sampled_from([None, cov(0.1), cov(0.7), cov(1.5), np.full((3, 3), np.nan)]),
    min_range_m=st.sampled_from([0.4, 0.6, 0.8, 1.5, 10.0]),
    link_age_s=st.sampled_from([0.0, 0.0, 0.0, 0.3, 0.8, 2.0, 5.0]),
    altitude_m=st.sampled_from([-1.0, -0.2, 0.3, 2.0, math.nan]),
    policy_asked=st.booleans(),
    target_m=st.sampled_from([math.nan, 0.8, 2.0, 2.0, 2.0, 5.0]),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(_health, min_size=1, max_size=120), st.sampled_from([P, SupervisorParams(progress_window_s=2.0)]))
def test_invariants_on_random_sequences(seq, params):
    sup = Supervisor(params)
    ds = []
    for x in seq:
        d = sup.step(x)
        ds.append(d)
        lost = x.link_age_s > P.link_lost_s
        if d.mode == Mode.BBA or not (x.policy_asked or lost):
            assert d.action is None
        else:
            assert d.action.shape == (3,) and np.all(np.isfinite(d.action)) and np.all(np.abs(d.action) <= 1.0)
        assert (d.mode in (Mode.HOLD, Mode.SURFACE)) == lost
        if d.mode == Mode.POLICY and d.action is not None:  # only a valid, timely answer in a clean step
            assert x.policy_asked and not d.faults and x.latency_s <= P.policy_deadline_s
            assert np.array_equal(d.action, np.clip(np.asarray(x.action, float), -1, 1).astype(np.float32))
        if d.mode == Mode.SURFACE:
            assert sup._alt_est < P.surface_altitude_m + P.surface_climb_mps * x.dt_s
    # every return to the policy follows recover_s of clean, clear steps
    t, times = 0.0, []
    for i, x in enumerate(seq):
        t += x.dt_s if i else 0.0
        times.append(t)
    for s in sup.switches:
        if s.to_mode != "policy":
            continue
        i = next(k for k in range(len(seq)) if times[k] == pytest.approx(s.t_s) and ds[k].mode == Mode.POLICY)
        j = i
        while j >= 0 and times[i] - times[j] <= P.recover_s - 1e-9:
            x = seq[j]
            assert x.policy_asked and not ds[j].faults and x.min_range_m >= P.collision_range_m
            j -= 1
        assert j >= 0  # the clear run started after a step that was not clear
    assert len(sup.switches) <= len(seq)


# -- the glue and the failure injector -------------------------------------------------------


class Counting:
    """A policy that counts its calls and answers a fixed action (or raises)."""

    def __init__(self, action=GOOD, exc=None):
        self.action, self.exc, self.calls, self.resets = action, exc, 0, 0

    def reset(self):
        self.resets += 1

    def act(self, obs):
        self.calls += 1
        if self.exc:
            raise self.exc
        return self.action


def _obs(min_range=5.0):
    o = np.zeros(26, np.float32)
    o[:20] = 5.0
    o[0] = min_range
    o[23:26] = (4.0, 0.5, -0.2)
    return o


def test_glue_runs_the_policy_every_step_and_flies_the_bba_on_a_fault():
    logs = []
    pol = Counting(exc=ValueError("observation contains NaN or inf"))
    sp = SupervisedPolicy(pol, log=logs.append)
    sp.reset()
    ctx = NavContext("lidar", 1.0)
    ref = BBA()
    for _ in range(5):
        a = sp.act(_obs(), ctx)
        assert np.array_equal(a, ref.act(_obs(), ctx))  # the BBA's action, exactly
    assert pol.calls == 5 and pol.resets == 1 and sp.mode == Mode.BBA
    assert logs == ["supervisor: t    0.0 s step 0: policy -> bba: policy_invalid: ValueError: observation "
                    "contains NaN or inf"]
    good = SupervisedPolicy(Counting())
    assert np.array_equal(good.act(_obs(), ctx), GOOD)
    assert good.act(_obs(min_range=0.6), ctx) is not None and good.mode == Mode.BBA
    fs = good.failsafe(2.0, 1.8)
    assert good.mode == Mode.HOLD and np.array_equal(fs, HOLD_ACTION)
    summ = good.summary()
    assert summ["steps_in_mode"] == {"policy": 1, "bba": 1, "hold": 1}
    assert [s["to"] for s in summ["switches"]] == ["bba", "hold"] and summ["params"]["recover_s"] == 2.0


def test_faulty_policy_fails_in_its_window():
    inner = Counting()
    for kind in FAULT_KINDS:
        f = FaultyPolicy.from_spec(inner, f"{kind}@3+2")
        if kind == "late":
            f.late_s = 0.01
        f.reset()
        outs = []
        for _ in range(7):
            try:
                outs.append(f.act(_obs()))
            except RuntimeError:
                outs.append("raised")
        ok = [isinstance(o, np.ndarray) and o.shape == (3,) and np.array_equal(o, GOOD) for o in outs]
        assert ok == ([True] * 7 if kind == "late" else [True, True, True, False, False, True, True]), kind
    f = FaultyPolicy.from_spec(inner, "nan@2")
    f.reset()
    assert [bool(np.isnan(f.act(_obs())).any()) for _ in range(6)] == [False, False, True, True, True, True]
    for bad in ("boom@3", "nan", "nan@x"):
        with pytest.raises(ValueError, match="fault"):
            FaultyPolicy.from_spec(inner, bad)


def test_docs_list_every_parameter_as_the_code_has_it():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "supervisor.md").read_text()
    for r in SupervisorParams.describe():
        row = f"| `{r['name']}` | {r['default']} | {r['unit']} | {r['min']} | {r['max']} | {r['doc']} |"
        assert row in doc, row


def test_supervisor_imports_without_torch_mujoco_or_gymnasium():
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys\nclass B:\n    def find_spec(self, name, path=None, target=None):\n"
            "        if name.split('.')[0] in ('torch', 'mujoco', 'gymnasium'):\n"
            "            raise ImportError('blocked: ' + name)\nsys.meta_path.insert(0, B())\n"
            "import huauv_stack.companion.supervisor, huauv_stack.companion.onnx_policy, huauv_stack.companion.bba\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 0, r.stderr


def test_a_second_hand_over_waits_recover_s_again():
    # a clear run that ended in a hand-back must not count for the next one: the policy faults
    # once after flying again, and the BBA keeps the vehicle for recover_s, not one step
    sup = Supervisor()
    first = modes(sup, [h(rng=0.55)] + [h(rng=3.0)] * (RECOVER_STEPS + 1))
    assert first[-1] == "policy"
    bad = np.full(3, np.nan, dtype=np.float32)
    again = modes(sup, [h(action=bad)] + [h(rng=3.0)] * (RECOVER_STEPS + 1))
    assert again == ["bba"] * (RECOVER_STEPS + 1) + ["policy"]
