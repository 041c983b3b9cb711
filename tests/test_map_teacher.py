"""The map teacher (huauv_stack/learn/map_teacher.py): its cost-to-go is the path length where
nothing is near, water costs more, closed voxels keep the clearance; flown on the real env it
arrives and keeps its clearance; as a demonstrator its labels are its answers for the true pose."""

import math
import tomllib

import numpy as np
import pytest

from huauv_stack.learn.agents.common import ReplayBuffer
from huauv_stack.learn.env import NavEnv
from huauv_stack.learn.evaluation import fly_trial
from huauv_stack.learn.imitation import ImitationConfig, _turned, relabelled_copies
from huauv_stack.learn.map_teacher import MapTeacher, MapTeacherParams, TeacherPose, teacher_pose
from huauv_stack.learn.trainer import DEMO_EPISODE_BASE, episode_seed, prefill_with_demonstrations
from sim.scenario import load_scenario, parse_scenario

EMPTY = """name = "empty"
[tank]
size_xy = [10.0, 10.0]
floor_z = -1.5
top_z = 4.5
water_z = 0.0
[task.air-water]
start = [-3.0, 0.0, 2.0]
target = [3.0, 0.0, -0.75]
"""


@pytest.fixture(scope="module")
def empty():
    return parse_scenario(tomllib.loads(EMPTY), "empty.toml")


def _togo_m(teacher, scn, target, p) -> float:
    f = teacher._field(scn, target)
    return float(f.togo[f.grid.flat(f.grid.index(p))])


def test_cost_to_go_is_the_path_length_where_nothing_is_near(empty):
    """Two points in air, both more than wide_clearance_m from every face: the cost-to-go is the
    straight distance, within the 26-neighbour grid's error (under 8 %) and a voxel."""
    t = MapTeacher()
    target, p = (-2.5, -2.0, 2.0), (2.5, 1.5, 2.5)
    straight = math.dist(target, p)
    assert straight <= _togo_m(t, empty, target, p) <= 1.08 * straight + 0.25


def test_a_metre_under_water_costs_water_cost_metres():
    """3 m of water: two points 1.5 m under the surface and over the floor (nothing within
    wide_clearance_m), 2 m apart. The way through the water costs water_cost x 2 m, less than
    climbing out (2 x 1.5 m of water) and back."""
    deep = parse_scenario(tomllib.loads(EMPTY.replace("floor_z = -1.5", "floor_z = -3.0")), "deep.toml")
    t = MapTeacher()
    togo = _togo_m(t, deep, (-1.0, 0.0, -1.5), (1.0, 0.0, -1.5))
    assert togo == pytest.approx(t.p.water_cost * 2.0, rel=0.1)


def test_voxels_nearer_than_the_least_clearance_are_closed():
    t = MapTeacher()
    scn = load_scenario("env1")
    f = t._field(scn, scn.task("air-water").target)
    closed = f.grid.clearance < t.p.min_clearance_m
    assert closed.any() and np.isinf(f.togo[closed]).all()
    assert np.isfinite(f.togo[~closed]).mean() > 0.99  # env1's open space is one piece


@pytest.mark.parametrize("task", ["air-water", "water-air"])
def test_the_map_teacher_flies_env1_and_keeps_its_clearance(task):
    """On the real env (EKF for the observation, the teacher reads the true pose): it arrives,
    and no range it sees falls under 0.6 m (it plans 0.65 m off every face)."""
    env = NavEnv(scenario="env1", task=task, mode="eval", localization="ekf", wind=True)
    t = MapTeacher()
    flight = fly_trial(env, lambda obs, info: t.act(obs, teacher_pose(env, info)), 0)
    assert flight.info["arrived"], flight.end
    assert flight.closest_range_m > 0.6


def test_the_map_teacher_is_faster_than_the_bba_teachers_in_env1():
    """env1 air-to-water: a path planned around the column, both axes used at once, where the
    bba-glide teachers fly 29-30 s (docs/navigation.md)."""
    env = NavEnv(scenario="env1", task="air-water", mode="eval", localization="ekf", wind=True)
    t = MapTeacher()
    flight = fly_trial(env, lambda obs, info: t.act(obs, teacher_pose(env, info)), 1)
    assert flight.info["arrived"]
    assert flight.info["t_air_s"] + flight.info["t_water_s"] < 24.0


def test_a_rotated_view_turns_the_teachers_pose_with_it(empty):
    pose = TeacherPose(empty, (0.0, 0.0, 2.0), 0.3, (3.0, 0.0, 2.0), "lidar")
    turned = _turned(pose, 2)
    from controllers.beams import beam_angles_rad

    ang = beam_angles_rad("lidar")
    assert turned.yaw_rad == pytest.approx(0.3 + 2 * (ang[-1] - ang[0]) / (len(ang) - 1))
    obs = np.zeros(26, np.float32)
    obs[:20] = 5.0
    imit = ImitationConfig(demonstrator="map", rotation_beams=1)
    (copy_obs, label), = relabelled_copies(MapTeacher(), [(obs, pose)], imit, 0, 0)
    # the copy is the view after a yaw of k = +-1 beams, labelled with the answer for the pose
    # turned by k: its heading error fell by k beams, and its label is the turned pose's
    spacing = (ang[-1] - ang[0]) / (len(ang) - 1)
    k = -round(float(copy_obs[24] - obs[24]) / spacing)
    assert k in (-1, 1)
    assert np.allclose(label, MapTeacher().act(copy_obs, _turned(pose, k)))
    assert not np.allclose(label, MapTeacher().act(copy_obs, _turned(pose, -k)))


def test_heading_jitter_is_refused_with_the_map_teacher():
    with pytest.raises(ValueError, match="heading_jitter_rad needs an observation-only demonstrator"):
        ImitationConfig(demonstrator="map", heading_jitter_rad=0.3).check()


def test_demonstrations_of_the_map_teacher_are_labelled_with_its_answers():
    env = NavEnv(mode="train", max_steps=15)
    executed, labelled = ReplayBuffer(100, 26, 3), ReplayBuffer(100, 26, 3)
    prefill_with_demonstrations(env, executed, 1, seed=3, imitation=ImitationConfig(demonstrator="map",
                                                                                     action_noise=0.3),
                                labelled=labelled)
    env2 = NavEnv(mode="train", max_steps=15)
    obs, info = env2.reset(seed=episode_seed(3, DEMO_EPISODE_BASE))
    assert np.allclose(MapTeacher().act(obs, teacher_pose(env2, info)), labelled.act[0])
    assert not np.allclose(executed.act[0], labelled.act[0])  # the executed action carries the noise


def test_params_are_frozen():
    with pytest.raises(AttributeError):
        MapTeacherParams().voxel_m = 0.5


def test_map_level_descends_only_near_the_target_and_crosses_the_surface_over_it():
    """map-level flies what a ring of ranges shows: in env1's air-to-water task it loses no height
    until within descent_radius_m (2 m) of the target, and it is in the water only over it."""
    from huauv_stack.learn.map_teacher import MAP_TEACHERS

    env = NavEnv(scenario="env1", task="air-water", mode="eval", localization="ekf", wind=True)
    t = MapTeacher(MAP_TEACHERS["map-level"])
    flight = fly_trial(env, lambda obs, info: t.act(obs, teacher_pose(env, info)), 0)
    assert flight.info["arrived"], flight.end
    traj = np.array(flight.trajectory_m)
    target = np.asarray(env.scenario.task("air-water").target)
    horiz = np.hypot(traj[:, 0] - target[0], traj[:, 1] - target[1])
    far = horiz > 2.2
    assert traj[far, 2].min() > traj[0, 2] - 0.1  # no height lost far from the target
    assert horiz[traj[:, 2] < 0.0].max() < 0.6  # under water only over the target
