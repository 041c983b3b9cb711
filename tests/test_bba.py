"""The behaviour-based algorithm flies the real env to the target, in both tasks."""

import numpy as np
import pytest

from huauv_stack.companion.bba import BBA, NavContext
from huauv_stack.learn.env import NavEnv


def _fly(name: str, scenario: str, task: str, seed: int) -> tuple[NavEnv, dict, float]:
    """One wind trial of a BBA variant: the env, the last info, and the closest of the live
    sensor's 20 ranges over the trial."""
    from huauv_stack.companion import observation as ob
    from huauv_stack.companion.bba import make_bba

    env = NavEnv(scenario=scenario, task=task, wind=True)
    bba = make_bba(name)
    obs, info = env.reset(seed=seed)
    closest = float(obs[: ob.N_RANGES].min())
    for _ in range(500):
        ctx = NavContext(info["range_sensor"], float(info["position_m"][2]))
        obs, _, term, trunc, info = env.step(bba.act(obs, ctx))
        closest = min(closest, float(obs[: ob.N_RANGES].min()))
        if term or trunc:
            break
    return env, info, closest


@pytest.mark.parametrize("task", ["air-water", "water-air"])
def test_bba_reaches_target_in_env1(task):
    env, info, _ = _fly("bba", "env1", task, 0)
    assert info["arrived"], info
    assert info["t_air_s"] > 0 and info["t_water_s"] > 0  # it crossed the surface
    assert np.linalg.norm(info["position_m"] - env.scenario.task(task).target) < 0.5


def test_glide_variant_ignores_altitude_is_memoryless_and_is_faster_air_to_water():
    """bba-glide's decisions come from the observation alone (the altitude in the context
    changes nothing, and it keeps no state), and gliding down on the way beats level flight
    then descent."""
    from huauv_stack.companion.bba import BbaParams
    from huauv_stack.learn.evaluation import run_row

    glide = BBA(BbaParams(glide=True))
    env = NavEnv(scenario="env1", task="air-water")
    obs, info = env.reset(seed=0)
    a_high = glide.act(obs, NavContext("lidar", 2.5))
    glide.reset()
    assert np.array_equal(a_high, glide.act(obs, NavContext("lidar", -0.7)))
    # the straight glide toward 1.3 m above the target (3.5 m below, 4.33 m away): about
    # -2.2 m x 0.25 m/s / 4.08 m = -0.135 m/s, i.e. -0.54 in policy units
    over = BbaParams().over_target_m
    assert a_high[1] == pytest.approx(-2.2 * 0.25 / (4.327 - over) / 0.25, abs=0.02)
    # and it has no memory: after a flight, its action on an observation is a fresh BBA's
    for _ in range(60):
        obs, _r, term, trunc, info = env.step(glide.act(obs, NavContext(info["range_sensor"], 1.0)))
    ctx = NavContext("lidar", 1.0)
    assert np.array_equal(glide.act(obs, ctx), BBA(BbaParams(glide=True)).act(obs, ctx))
    rows = {p: run_row(p, "env1", "air-water", trials=3, seed=0, progress=False)[0] for p in ("bba", "bba-glide")}
    assert rows["bba-glide"]["successes"] == rows["bba"]["successes"] == 3
    mission = {p: r["t_air_mean"] + r["t_water_mean"] for p, r in rows.items()}
    assert mission["bba-glide"] < mission["bba"] - 4.0, mission


@pytest.mark.parametrize("glide", [False, True])
def test_no_turn_near_the_target_creeps_toward_it_and_closes_vertically(glide):
    """Within no_turn_m of the target the yaw change is zero whatever the heading error (a
    target almost below has a heading error of EKF noise, and a turn under water sweeps the
    sonar onto what is beside the vehicle); it moves forward only toward a target ahead, at the
    approach gain x the horizontal distance x cos(heading error), and goes on closing the depth."""
    from huauv_stack.companion import observation as ob
    from huauv_stack.companion.bba import BbaParams

    p = BbaParams(glide=glide)
    assert p.over_target_m < 0.2 < p.no_turn_m
    obs = np.zeros(26, np.float32)
    obs[: ob.N_RANGES] = ob.RANGE_MAX_M  # nothing in sight
    horiz, dz = 0.2, -0.4
    dist, elev = float(np.hypot(horiz, dz)), float(np.arctan2(dz, horiz))
    ctx = NavContext("sonar", -0.6)
    for heading_err in (2.5, -2.0, 0.6):
        obs[23:26] = dist, heading_err, elev
        cmd = ob.scale_action(BBA(p).act(obs, ctx))
        assert cmd.yaw_change_rad == 0.0
        ahead = max(np.cos(heading_err), 0.0)
        assert cmd.forward_mps == pytest.approx(p.approach_gain_ps * horiz * ahead, abs=1e-6)
        assert cmd.vertical_mps < -0.05  # still going down to the target's depth
    # beyond no_turn_m it turns toward a target behind it, as before
    obs[23:26] = 1.0, 2.5, 0.0
    assert ob.scale_action(BBA(p).act(obs, ctx)).yaw_change_rad == pytest.approx(ob.MAX_YAW_STEP_RAD, abs=1e-6)


@pytest.mark.parametrize("trial_seed", [1, 2, 4])
def test_glide_descends_over_env2_target_without_touching_the_pipe_beside_it(trial_seed):
    """env2's air-water target lies 0.65 m from the axis of the underwater pipe at z = -0.5;
    this vehicle's rotor-tip radius (0.38 m) plus the pipe's (0.15 m) leaves 0.12 m. These EKF
    trials touched the pipe when the descent began 0.25 m short of the target; beginning within
    over_target_m = 0.1 m, and not turning within no_turn_m, they arrive."""
    from huauv_stack.learn.evaluation import run_trial

    r = run_trial("bba-glide", "env2", "air-water", trial_seed, "ekf")
    assert r.success, r.end
    assert r.t_water_s > 0.0


def test_glide_late_flies_level_until_within_descend_within_m_of_a_target_far_below():
    """bba-glide-late is bba-glide but for one rule: with the target more than above_target_m
    below, it holds its altitude (vertical speed 0) until within descend_within_m (2 m)
    horizontally, then glides down exactly as bba-glide; a target above is flown to alike."""
    from huauv_stack.companion import observation as ob
    from huauv_stack.companion.bba import BBA_VARIANTS, BbaParams, make_bba

    assert BBA_VARIANTS["bba-glide-late"] == BbaParams(glide=True, descend_within_m=2.0)
    obs = np.zeros(26, np.float32)
    obs[: ob.N_RANGES] = ob.RANGE_MAX_M
    ctx = NavContext("lidar", 2.0)

    def cmd(name, horiz, dz):
        obs[23:26] = float(np.hypot(horiz, dz)), 0.0, float(np.arctan2(dz, horiz))
        return ob.scale_action(make_bba(name).act(obs, ctx))

    far, near = cmd("bba-glide-late", 4.0, -3.0), cmd("bba-glide", 4.0, -3.0)
    assert far.vertical_mps == 0.0 and far.forward_mps == pytest.approx(ob.MAX_FORWARD_MPS, rel=1e-3)
    assert near.vertical_mps < -0.05  # bba-glide is already on its way down
    for horiz, dz in ((1.9, -3.0), (4.0, -1.0), (4.0, 0.8)):  # within 2 m; not far below; above
        late, glide = cmd("bba-glide-late", horiz, dz), cmd("bba-glide", horiz, dz)
        assert late == glide, (horiz, dz)
    with pytest.raises(ValueError, match="bba-glide-late"):
        make_bba("bba-late")


def test_glide_late_keeps_the_leg_in_air_where_bba_glide_dives_under_a_pipe_rack(tmp_path):
    """Validation scenario proc500021, air-water: a rack of three horizontal pipes (the lowest
    dipping into the water) stands between the start at 2.2 m and a target 1.8 m deep. bba-glide
    glides down from the start, meets the rack in its LIDAR plane, follows it down to the
    surface and collides there; bba-glide-late stays within 0.1 m of its start altitude until
    within 2.1 m of the target (2 m plus a step's travel), crosses the surface there, and arrives."""
    from huauv_stack.learn.evaluation import run_trial, write_suite_scenarios

    path = str(write_suite_scenarios("validation", tmp_path, count=22)[21])
    assert path.endswith("proc500021.toml")
    glide = run_trial("bba-glide", path, "air-water", 0, "ekf")
    late = run_trial("bba-glide-late", path, "air-water", 0, "ekf")
    assert not glide.success and glide.collision
    assert late.success, late.end
    traj = late.trajectory_m
    target = np.array([4.3579, 3.3274, -1.7604])
    horiz = np.hypot(*(traj[:, :2] - target[:2]).T)
    far = horiz > 2.1
    assert far[:20].all() and np.abs(traj[far, 2] - traj[0, 2]).max() < 0.1
    assert (traj[far, 2] > 0.0).all() and traj[-1, 2] < -1.2


@pytest.mark.parametrize("task", ["air-water", "water-air"])
def test_glide_near_is_glide_late_following_contours_nearer_and_flies_env2(task):
    """bba-glide-near differs from bba-glide-late in follow_m alone (0.8 m against 1 m: the
    contour distance and the look-ahead), and it still flies env2's half wall and pipe."""
    from dataclasses import replace

    from huauv_stack.companion.bba import BBA_VARIANTS
    from huauv_stack.learn.evaluation import run_trial

    assert BBA_VARIANTS["bba-glide-near"] == replace(BBA_VARIANTS["bba-glide-late"], follow_m=0.8)
    r = run_trial("bba-glide-near", "env2", task, 0, "ekf")
    assert r.success, r.end


def test_glide_wide_is_glide_late_with_a_wider_corridor_and_passes_env2_above_the_supervisor_floor():
    """bba-glide-wide, the bundled recipe's demonstrator in sessions 14-20, differs from
    bba-glide-late in corridor_half_m alone (0.75 m against 0.65 m). In env2's water-air task
    bba-glide-late passes the walls at 0.60-0.61 m, at the supervisor's collision floor (0.6 m),
    so its students, a few cm closer, are handed over; bba-glide-wide keeps more than 5 cm more."""
    from dataclasses import replace

    from huauv_stack.companion.bba import BBA_VARIANTS
    from huauv_stack.companion.supervisor import SupervisorParams

    assert BBA_VARIANTS["bba-glide-wide"] == replace(BBA_VARIANTS["bba-glide-late"], corridor_half_m=0.75)
    floor_m = SupervisorParams().collision_floor_m
    for seed in range(3):
        _, late, late_m = _fly("bba-glide-late", "env2", "water-air", seed)
        _, wide, wide_m = _fly("bba-glide-wide", "env2", "water-air", seed)
        assert late["arrived"] and wide["arrived"]
        assert late_m < floor_m + 0.02, (seed, late_m)  # at the floor
        assert wide_m > floor_m + 0.05, (seed, wide_m)  # clear of it


def test_variant_specs_are_registry_names_or_field_changes():
    from dataclasses import replace

    from huauv_stack.companion.bba import BBA_VARIANTS, variant_params

    late = BBA_VARIANTS["bba-glide-late"]
    assert variant_params("bba-glide-late") == late
    assert (variant_params("bba-glide-late@follow_m=1.2;corridor_half_m=0.75")
            == replace(late, follow_m=1.2, corridor_half_m=0.75))
    with pytest.raises(ValueError, match="no BBA variant 'bba-late'"):
        variant_params("bba-late")
    with pytest.raises(ValueError, match="'glide=1'"):
        variant_params("bba-glide-late@glide=1")  # not a number field
    with pytest.raises(ValueError, match="'x' is not a number"):
        variant_params("bba-glide-late@follow_m=x")


_TANK_10M = """
[tank]
size_xy = [10.0, 10.0]
floor_z = -1.5
top_z = 4.5
water_z = 0.0
"""  # env1's tank, empty

_GAP_SCENARIO = 'name = "gap"\n' + _TANK_10M + """[[obstacle]]
kind = "box"
center = [-2.875, 0.0, 1.5]
size = [4.25, 0.2, 6.0]
yaw_deg = 0.0
[[obstacle]]
kind = "box"
center = [2.875, 0.0, 1.5]
size = [4.25, 0.2, 6.0]
yaw_deg = 0.0
[task.air-water]
start = [0.6, 3.0, 1.5]
target = [-0.4, -3.0, -0.6]
[task.water-air]
start = [-0.4, -3.0, -0.6]
target = [0.6, 3.0, 1.5]
"""


@pytest.mark.parametrize("task", ["air-water", "water-air"])
def test_glide_squeeze_passes_a_gap_narrower_than_the_wide_corridor(tmp_path, task):
    """A wall across the tank, floor to top, with a 1.45 m gap: bba-glide-wide's
    corridor (2 x 0.75 m) does not fit, and it turns back and forth in front of the gap until the
    step limit; bba-glide-squeeze, the same BBA that also takes directions free in a 2 x 0.65 m
    corridor, goes through and arrives, every range staying above the 0.5 m collision range."""
    from dataclasses import replace

    from huauv_stack.companion.bba import BBA_VARIANTS
    from huauv_stack.learn.evaluation import run_trial

    assert BBA_VARIANTS["bba-glide-squeeze"] == replace(BBA_VARIANTS["bba-glide-wide"], squeeze_half_m=0.65)
    path = tmp_path / "gap.toml"
    path.write_text(_GAP_SCENARIO)
    wide = run_trial("bba-glide-wide", str(path), task, 0, "ekf")
    assert not wide.success and wide.end == "time-out", wide.end
    _, info, closest_m = _fly("bba-glide-squeeze", str(path), task, 0)
    assert info["arrived"], info
    assert closest_m > 0.55, closest_m
    # the trial's closest range, as the evaluation records it: through the gap the nearer edge is
    # at most its half width (0.725 m) away; the wide BBA, which never enters, stays further off
    squeeze = run_trial("bba-glide-squeeze", str(path), task, 0, "ekf")
    assert squeeze.success and 0.6 < squeeze.closest_range_m < 0.725 < wide.closest_range_m + 0.01, (
        squeeze.closest_range_m, wide.closest_range_m)


def test_glide_squeeze_keeps_the_wide_margin_where_the_wide_corridor_fits():
    """Where a 2 x 0.75 m corridor is free, the squeeze's narrower directions cost 0.5 rad more and
    are not taken: in env2's water-air task it passes the walls as far off as bba-glide-wide."""
    from huauv_stack.companion.supervisor import SupervisorParams

    floor_m = SupervisorParams().collision_floor_m
    for seed in range(2):
        _, info, closest_m = _fly("bba-glide-squeeze", "env2", "water-air", seed)
        assert info["arrived"] and closest_m > floor_m + 0.05, (seed, closest_m)


_BAND_TOP_M = 1.2 + 0.82  # the band's top: 0.02 m above the air-water start
_BAND_SCENARIO = 'name = "band"\n' + _TANK_10M + """[[obstacle]]
kind = "box"
center = [0.0, 0.0, 1.61]
size = [0.3, 6.0, 0.82]
yaw_deg = 0.0
[task.air-water]
start = [-3.5, 0.0, 2.0]
target = [3.5, 0.0, -1.0]
[task.water-air]
start = [3.5, 0.0, -1.0]
target = [-3.5, 0.0, 2.0]
"""


@pytest.fixture(scope="module")
def band_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("band") / "band.toml"
    path.write_text(_BAND_SCENARIO)
    return str(path)


def _over_band_min_z_m(traj: np.ndarray) -> float:
    return float(traj[np.abs(traj[:, 0]) < 0.6, 2].min())


def test_glide_climb_sees_a_top_that_the_level_leg_meets_unseen(band_path):
    """A band in air across the way, its top 0.02 m above the start's altitude: between the hull's
    bottom (0.045 m below the centre) and the LIDAR ring (0.075 m above), where no beam returns.
    bba-glide-squeeze flies its air leg level and meets the top with every beam free the step
    before ("outside the ring's plane"), in every trial; bba-glide-climb, the same BBA climbing
    0.2 m per metre on the level leg, is 0.4 m higher over the band and arrives. It climbs no more
    than 3.5 m over the target (plus the controller's overshoot)."""
    from dataclasses import replace

    from huauv_stack.companion.bba import BBA_VARIANTS
    from huauv_stack.learn.evaluation import run_trial

    assert BBA_VARIANTS["bba-glide-climb"] == replace(
        BBA_VARIANTS["bba-glide-squeeze"], level_climb_slope=0.2, level_climb_cap_m=3.5)
    for seed in range(2):
        level = run_trial("bba-glide-squeeze", band_path, "air-water", seed, "ekf")
        assert level.end == "contact (lidar), moving forward, outside the ring's plane", level.end
        climb = run_trial("bba-glide-climb", band_path, "air-water", seed, "ekf")
        assert climb.success, climb.end
        assert _over_band_min_z_m(climb.trajectory_m) > _BAND_TOP_M + 0.3
        assert climb.trajectory_m[:, 2].max() < -1.0 + 3.5 + 0.15


@pytest.mark.parametrize("algo", ["td3-lstm", "sac-lstm"])
def test_a_student_of_the_climbing_teacher_climbs_over_the_band(band_path, algo):
    """The climb probe's students (benchmarks/climb_probe/, seed 0; docs/agents.md, "A climbing
    teacher") learned the climb from the observation alone: over the band of the test above they
    pass at least 0.3 m above its top."""
    from pathlib import Path

    from huauv_stack.learn.evaluation import run_trial

    root = Path(__file__).resolve().parents[1]
    student = root / "benchmarks" / "climb_probe" / algo / "seed_0" / "policies" / "episode_00150.npz"
    climb = run_trial(str(student), band_path, "air-water", 0, "ekf")
    assert climb.success, climb.end
    assert _over_band_min_z_m(climb.trajectory_m) > _BAND_TOP_M + 0.3


def test_the_bundled_td3_lstm_meets_the_band_outside_the_rings_plane(band_path):
    """The bundled td3-lstm, a student of the level teacher, meets that band's top unseen."""
    from huauv_stack.learn.evaluation import run_trial

    level = run_trial("bundled:td3-lstm", band_path, "air-water", 0, "ekf")
    assert level.end == "contact (lidar), moving forward, outside the ring's plane", level.end


def _sweep_module():
    """benchmarks/bba_descent_sweep.py as a module (benchmarks/ is not a package)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bba_descent_sweep.py"
    spec = importlib.util.spec_from_file_location("bba_descent_sweep", path)
    sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sweep)
    return sweep


def test_the_sweep_names_a_bad_held_field_before_it_flies(capsys):
    """benchmarks/bba_descent_sweep.py --set holds other BbaParams fields for every value; a field
    that is not a number field of BbaParams is a one-line error before any trial is flown."""
    sweep = _sweep_module()
    with pytest.raises(SystemExit):
        sweep.main(["--base", "bba-glide-wide", "--set", "squeeze_cost=7", "--param", "squeeze_half_m",
                    "--values", "0.65"])
    assert "'squeeze_cost=7' is not FIELD=VALUE of a number field" in capsys.readouterr().err


def test_a_sweep_of_climb_first_m_records_the_value_flown():
    """A sweep's row keeps the base's climb_first_m beside the swept field; sweeping climb_first_m
    itself, the row holds the swept value (it once held the base's 1.0)."""
    sweep = _sweep_module()
    suite = {"successes": 140, "trials": 240, "misses": {"time-out": 41}}
    env1 = {"successes": 10, "trials": 10, "t_air_mean": 24.0, "t_water_mean": 2.8}
    row = sweep.sweep_row("bba-glide-wide", [], 1.0, "climb_first_m", 10.0, suite, env1)
    assert row["climb_first_m"] == 10.0 and row["env1_aw_time_s"] == 26.8
    row = sweep.sweep_row("bba-glide-wide", [], 1.0, "above_target_m", 0.05, suite, env1)
    assert row["climb_first_m"] == 1.0 and row["above_target_m"] == 0.05


def test_glide_swift_reads_its_speed_in_a_narrower_corridor_than_it_steers_in():
    """A return 0.7 m beside the way and 0.9 m ahead lies in bba-glide-climb's 0.75 m corridor, so
    that teacher slows to (0.9 - 0.7) / 0.6 of full speed, though going on would pass it 0.7 m off;
    bba-glide-swift reads the free length in a 0.6 m corridor and goes on at full speed."""
    from dataclasses import replace

    from controllers.beams import beam_angles_rad
    from huauv_stack.companion import observation as ob
    from huauv_stack.companion.bba import BBA_VARIANTS

    assert BBA_VARIANTS["bba-glide-swift"] == replace(BBA_VARIANTS["bba-glide-climb"], room_half_m=0.6, align_deg=45.0)
    ang = beam_angles_rad("lidar")
    r = np.full(ang.shape, 10.0)
    i = int(np.argmin(np.abs(ang - np.arctan2(0.7, 0.9))))
    r[i] = 0.9 / np.cos(ang[i])  # 0.9 m ahead, about 0.7 m to the left
    lateral_m = r[i] * np.sin(ang[i])
    assert 0.6 < lateral_m < 0.75
    climb = BBA(BBA_VARIANTS["bba-glide-climb"])._speed_and_yaw(r, ang, 0.0, 0.75)[0]
    swift = BBA(BBA_VARIANTS["bba-glide-swift"])._speed_and_yaw(r, ang, 0.0, 0.75)[0]
    assert climb == pytest.approx(ob.MAX_FORWARD_MPS * (0.9 - 0.7) / 0.6)
    assert swift == ob.MAX_FORWARD_MPS


def test_glide_swift_passes_the_env1_riser_sooner_and_as_far_off():
    """In env1 air-to-water the climbing teacher crawls past the riser on its way (every other step
    at a stop); bba-glide-swift flies the mission at least 3 s sooner, its closest range still over
    the supervisor's 0.6 m floor."""
    from huauv_stack.companion.supervisor import SupervisorParams
    from huauv_stack.learn.evaluation import run_trial

    floor_m = SupervisorParams().collision_floor_m
    for seed in range(3):
        climb = run_trial("bba-glide-climb", "env1", "air-water", seed, "ekf")
        swift = run_trial("bba-glide-swift", "env1", "air-water", seed, "ekf")
        assert climb.success and swift.success, (climb.end, swift.end)
        assert swift.t_air_s + swift.t_water_s < climb.t_air_s + climb.t_water_s - 3.0
        assert swift.closest_range_m > floor_m + 0.05, swift.closest_range_m
