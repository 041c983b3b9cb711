"""The supervisor in closed loop on the real env (huauv_stack.learn.env.NavEnv: MuJoCo physics, the EKF, wind
and sensor noise): a learned policy made to fail mid-mission (failure injection: it starts
answering NaN, raising, out of range or the wrong shape) is replaced by the BBA on that very step
and the mission still ends at the target; a policy flying into a column is taken over before
the collision; a late policy hands over and comes back; a telemetry outage underwater holds,
then surfaces, then the mission goes on.

The learned policy is a numpy Policy file (the format training writes) whose weights are set by
hand to a go-to-goal law, so that what it does before the fault is known: turn to the target
bearing, go forward when aligned, climb or descend with the elevation angle. It has no obstacle
avoidance: on env1's tasks its straight line meets the column at (2, -2).
"""

from __future__ import annotations

import numpy as np
import pytest

from huauv_stack.companion import observation as ob
from huauv_stack.companion.bba import BBA, NavContext
from huauv_stack.companion.policy import load_policy
from huauv_stack.companion.supervisor import FaultyPolicy, Mode, SupervisedPolicy, SupervisorParams
from huauv_stack.learn.agents.common import save_policy
from huauv_stack.learn.env import NavEnv

P = SupervisorParams()


def write_go_to_goal_policy(path):
    """Hidden ReLU units: |heading error| (two), elevation (two), a bias unit; outputs
    forward tanh(2 - 4 |h|), vertical tanh(3 e), yaw change tanh(3 h). Returns path."""
    w, b = np.zeros((5, 26)), np.zeros(5)
    w[0, 24], w[1, 24], w[2, 25], w[3, 25], b[4] = 1.0, -1.0, 1.0, -1.0, 1.0
    m = np.zeros((3, 5))
    m[0, 4], m[0, 0], m[0, 1] = 2.0, -4.0, -4.0
    m[1, 2], m[1, 3] = 3.0, -3.0
    m[2, 0], m[2, 1] = 3.0, -3.0
    save_policy(path, {"body.0.weight": w, "body.0.bias": b, "mean.weight": m, "mean.bias": np.zeros(3)},
                {"algo": "go-to-goal", "arch": "mlp", "window": 1, "obs_dim": 26, "act_dim": 3,
                 "obs_offset": [0.0] * 26, "obs_scale": [1.0] * 26})
    return path


@pytest.fixture(scope="module")
def goal_policy(tmp_path_factory):
    return write_go_to_goal_policy(tmp_path_factory.mktemp("policy") / "go-to-goal.npz")


_ENVS: dict = {}


def env_for(task):
    if task not in _ENVS:
        _ENVS[task] = NavEnv(scenario="env1", task=task, mode="eval", localization="ekf", wind=True,
                             sensor_noise=True)
    return _ENVS[task]


def mission(task, agent, seed=0, outage=None):
    """Fly one env1 mission. agent: a SupervisedPolicy, a bare policy (act(obs)) or a BBA.
    outage (first step, steps): the telemetry stops; meanwhile the autopilot flies the last
    setpoint until the supervisor's failsafe answers (after link_lost_s of silence)."""
    env = env_for(task)
    obs, info = env.reset(seed=seed)
    agent.reset()
    pos, modes, dist, last, last_call = [info["position_m"]], [], [], None, 0
    while True:
        k = env.steps
        dist.append(float(np.linalg.norm(info["target_m"] - info["position_m"])))
        ctx = NavContext(info["range_sensor"], float(info["position_m"][2] - env.scenario.tank.water_z))
        if outage and outage[0] <= k < outage[0] + outage[1]:
            age = (k - outage[0] + 1) * ob.STEP_S
            if age > P.link_lost_s:
                a, last_call = agent.failsafe(age, (k - last_call) * ob.STEP_S), k
            else:
                a = last
        elif isinstance(agent, SupervisedPolicy):
            # the estimate's covariance, as the navigator has it from its EKF
            a = agent.act(obs, ctx, env._estimate.position_cov, 0.0, (k - last_call) * ob.STEP_S)
            last_call = k
        elif isinstance(agent, BBA):
            a = agent.act(obs, ctx)
        else:
            a = agent.act(obs)
        last = a
        modes.append(str(agent.mode) if isinstance(agent, SupervisedPolicy) else "-")
        obs, _r, term, trunc, info = env.step(a)
        pos.append(info["position_m"])
        if term or trunc:
            break
    dist.append(float(np.linalg.norm(info["target_m"] - info["position_m"])))
    return {"info": info, "steps": env.steps, "t_s": info["t_air_s"] + info["t_water_s"], "modes": modes,
            "pos": np.array(pos), "dist": np.array(dist)}


@pytest.fixture(scope="module")
def bba_time():
    return {task: mission(task, BBA())["t_s"] for task in ("air-water", "water-air")}


@pytest.mark.parametrize("task,kind,at", [("air-water", "nan", 30), ("air-water", "raise", 30),
                                          ("air-water", "range", 30), ("air-water", "shape", 30),
                                          ("water-air", "nan", 16)])
def test_policy_fails_mid_mission_the_bba_takes_over_and_arrives(goal_policy, bba_time, task, kind, at):
    faulty = FaultyPolicy(load_policy(goal_policy), kind, after=at)
    sp = SupervisedPolicy(faulty)
    r = mission(task, sp)
    s = sp.switches
    print(f"\n{task} {kind}@{at}: {'arrived' if r['info']['arrived'] else 'FAILED'} in {r['t_s']:.1f} s "
          f"({r['steps']} steps; BBA alone {bba_time[task]:.1f} s); distance {r['dist'][0]:.2f} m at the start, "
          f"{r['dist'][at]:.2f} m at the fault; switches: {[str(x) for x in s]}")
    # the policy flew every step before the fault, and made headway: at least half of what the
    # action's 0.25 m/s could give in those steps (0.75 m at step 30). The water-air fault comes at
    # step 16, while climbing out: with yaw that works underwater the toy policy's turn towards the
    # target brings a column within the supervisor's 0.8 m margin at step 17 (a hand-over for
    # collision_imminent, which is not what this test is about)
    assert r["modes"][:at] == ["policy"] * at
    assert r["dist"][at] < r["dist"][0] - 0.5 * at * ob.STEP_S * ob.MAX_FORWARD_MPS
    # on the faulty step itself the BBA flew, and the policy never came back
    assert len(s) == 1 and (s[0].step, s[0].from_mode, s[0].to_mode) == (at, "policy", "bba")
    assert s[0].reasons[0].startswith("policy_invalid")
    assert set(r["modes"][at:]) == {"bba"}
    assert "uncertainty" not in sp.summary()["fault_steps"]  # the EKF stayed confident all along
    # the mission still ends at the target (judged on ground truth), without a collision
    assert r["info"]["arrived"] and not r["info"]["collided"] and r["dist"][-1] < ob.ARRIVAL_M
    assert r["t_s"] <= 1.25 * bba_time[task]

    # without the supervisor the same fault ends the mission on that step
    raw = FaultyPolicy(load_policy(goal_policy), kind, after=at)
    with pytest.raises((ob.ActionError, RuntimeError)):
        mission(task, raw)
    assert raw.calls == at + 1


@pytest.mark.parametrize("params", [SupervisorParams(imminent_window_s=0.0), P], ids=["one-step", "fitted-2s-default"])
def test_collision_guard_takes_over_before_the_column(goal_policy, params):
    """The default (the closing speed fitted over imminent_window_s) and the one-step speed it
    replaced both take the vehicle from a policy with no obstacle avoidance before it reaches
    env1's column."""
    raw = mission("air-water", load_policy(goal_policy))
    assert raw["info"]["collided"] and raw["steps"] < 60  # alone, the policy flies into the column
    sp = SupervisedPolicy(load_policy(goal_policy), params)
    r = mission("air-water", sp)
    s = sp.switches
    print(f"\ncollision guard: alone collided at step {raw['steps']}; supervised {r['info']['arrived']} in "
          f"{r['t_s']:.1f} s; switches: {[str(x) for x in s]}")
    assert s[0].to_mode == "bba" and s[0].reasons[0].startswith("collision_imminent")
    assert s[0].step < raw["steps"]
    assert r["info"]["arrived"] and not r["info"]["collided"]


def test_late_policy_hands_over_and_comes_back(goal_policy):
    # late at steps 5-7, while every range is over 1.5 m (later the column comes within collision_clear_m)
    faulty = FaultyPolicy(load_policy(goal_policy), "late", after=5, duration=3, late_s=0.15)
    sp = SupervisedPolicy(faulty)
    r = mission("air-water", sp)
    s = sp.switches
    print(f"\nlate policy: switches {[str(x) for x in s]}")
    assert (s[0].step, s[0].to_mode) == (5, "bba") and s[0].reasons[0].startswith("policy_late")
    back = 8 + round(P.recover_s / ob.STEP_S)  # first clear step + recover_s
    assert (s[1].step, s[1].to_mode) == (back, "policy")
    assert r["modes"][5:back] == ["bba"] * (back - 5) and r["modes"][back] == "policy"
    assert r["info"]["arrived"] and not r["info"]["collided"]


def test_telemetry_outage_underwater_holds_then_surfaces_then_goes_on(goal_policy):
    """env1 water-air starts at 1 m depth; the telemetry stops at step 10 for 12 s."""
    first, n = 10, 60
    sp = SupervisedPolicy(load_policy(goal_policy))
    r = mission("water-air", sp, outage=(first, n))
    m, z = r["modes"], r["pos"][:, 2]
    s = sp.switches
    print(f"\noutage: switches {[str(x) for x in s]}\n z at the loss {z[first]:.2f} m, at the first "
          f"failsafe tick {z[first + 7]:.2f} m, at the end of the outage {z[first + n]:.2f} m")
    lost = first + next(j for j in range(n) if (j + 1) * ob.STEP_S > P.link_lost_s)  # silent 1.6 s > 1.5 s
    hold_end = lost + round(P.lost_hold_s / ob.STEP_S)
    assert m[first:lost] == ["policy"] * (lost - first)  # the autopilot flies the last setpoint
    assert m[lost:hold_end] == ["hold"] * (hold_end - lost)
    assert [x.to_mode for x in s[:3]] == ["hold", "surface", "hold"]
    # holding: the vehicle has stopped within 1 s (under 2 cm per 0.2 s over the last second)
    assert np.abs(np.diff(r["pos"][hold_end - 5 : hold_end + 1], axis=0)).max() < 0.02
    surf = [i for i, x in enumerate(m) if x == "surface"]
    assert surf[0] == hold_end and z[surf[0]] < 0.0
    assert np.all(np.diff(z[surf[0] + 5 : surf[-1] + 1]) > 0.0)  # climbing all the way
    surfaced = surf[-1] + 1
    assert P.surface_altitude_m - 0.25 <= z[surfaced] <= P.surface_altitude_m + 0.25  # dead reckoning held up
    assert set(m[surfaced : first + n]) == {"hold"}
    assert np.ptp(z[surfaced + 5 : first + n]) < 0.3 and z[first + n] > 0.0  # held out of the water
    # the link comes back: the BBA first, then the policy; the mission reaches the target
    assert s[3].to_mode == "bba" and s[3].reasons[0].startswith("link restored")
    assert m[first + n] == "bba" and "policy" in m[first + n :]
    assert r["info"]["arrived"] and not r["info"]["collided"]


def test_bba_alone_under_the_supervisor_is_the_bba(bba_time):
    sp = SupervisedPolicy(None)
    r = mission("air-water", sp)
    assert set(r["modes"]) == {str(Mode.BBA)} and not sp.switches
    assert r["info"]["arrived"] and r["t_s"] == pytest.approx(bba_time["air-water"])


def test_window_hand_back_beside_the_column_is_why_it_is_not_the_default(goal_policy):
    # the mission of test_late_policy_hands_over_and_comes_back. The go-to-goal policy has no
    # obstacle avoidance: the default hands it the vehicle back only past the column; the 2 s
    # window at 0.6 m hands it back beside the column, it steers into it, and the floor's 0.1 m
    # to the collision range is too little for the BBA to stop it (without the late steps the
    # same policy gets through with a second hand-over: it is a matter of where it is handed back)
    window = SupervisorParams(handback_window_s=2.0, handback_range_m=0.6)
    runs = {}
    for name, params in (("default", P), ("window", window)):
        faulty = FaultyPolicy(load_policy(goal_policy), "late", after=5, duration=3, late_s=0.15)
        sp = SupervisedPolicy(faulty, params)
        runs[name] = (mission("air-water", sp), sp.switches)
    r, s = runs["default"]
    assert r["info"]["arrived"] and not r["info"]["collided"]
    r, s = runs["window"]
    backs = [x for x in s if x.to_mode == "policy"]
    assert r["info"]["collided"] and backs
    last = [x for x in s if x.to_mode == "bba"][-1]
    assert last.reasons[0].startswith("collision_imminent") and last.step > backs[0].step
    assert r["steps"] - last.step <= 5  # the contact comes within a second of the last hand-over


class StallsAfter:
    """The go-to-goal policy until act number `at`, then hovering on the spot (forward 0, no
    climb, no turn) for the rest of the mission: the demo's time-out, a policy that stops short."""

    def __init__(self, inner, at: int):
        self.inner, self.at, self.calls = inner, at, 0

    def reset(self) -> None:
        self.calls = 0
        self.inner.reset()

    def act(self, obs):
        self.calls += 1
        a = self.inner.act(obs)
        return a if self.calls <= self.at else ob.unscale_command(ob.VelocityCommand(0.0, 0.0, 0.0))


def test_a_policy_that_stops_short_times_out_alone_and_the_progress_check_hands_it_to_the_bba(goal_policy):
    """env1 water-air from 1 m depth; the policy stops climbing and hovers from step 10 on."""
    at = 10
    alone = mission("water-air", SupervisedPolicy(StallsAfter(load_policy(goal_policy), at)))
    assert alone["steps"] == ob.MAX_STEPS and not alone["info"]["arrived"]  # no other check fires
    assert set(alone["modes"]) == {"policy"}
    params = SupervisorParams(progress_window_s=10.0)
    sp = SupervisedPolicy(StallsAfter(load_policy(goal_policy), at), params)
    r = mission("water-air", sp)
    s = sp.switches
    print(f"\nstops short: alone {alone['steps']} steps, at {alone['dist'][-1]:.2f} m; with the progress check "
          f"{'arrived' if r['info']['arrived'] else 'FAILED'} in {r['t_s']:.1f} s; switches {[str(x) for x in s]}")
    assert s[0].to_mode == "bba" and s[0].reasons[0].startswith("no_progress")
    # the window after the policy stopped, and after the vehicle coasted (under 3 s: measured 1.8 s)
    window = round(params.progress_window_s / ob.STEP_S)
    assert at + window < s[0].step <= at + window + 15
    assert r["info"]["arrived"] and not r["info"]["collided"]
