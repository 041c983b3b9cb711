"""benchmarks/unseen_contacts.py: the face a contact outside the ring's plane met, and the heights,
on hand-made obstacles and on a real trial of the demonstrator in the real simulator."""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import unseen_contacts as uc  # noqa: E402

from huauv_stack.learn.evaluation import run_trial, write_suite_scenarios  # noqa: E402
from sim.scenario import Box, Cylinder, Pipe, load_scenario  # noqa: E402


def test_the_face_met_is_the_one_the_hull_centre_is_beyond():
    wall = Box(center=(0.0, 0.0, 0.5), size=(4.0, 0.3, 1.0))  # top at 1.0 m
    assert uc.face_met(wall, np.array([0.0, 0.0, 1.04])) == ("box top", pytest.approx(0.04))
    assert uc.face_met(wall, np.array([0.0, 0.0, -0.03]))[0] == "box bottom"
    assert uc.face_met(wall, np.array([0.0, 0.3, 0.5])) == ("box side", 0.0)
    pipe = Pipe(start=(-2.0, 1.0, 1.5), end=(2.0, 1.0, 1.5), radius=0.1)
    assert uc.face_met(pipe, np.array([0.0, 1.0, 1.65])) == ("pipe from above", pytest.approx(0.05))
    assert uc.face_met(pipe, np.array([0.0, 1.0, 1.3])) == ("pipe from below", pytest.approx(-0.1))
    riser = Cylinder(center=(0.0, 0.0), radius=0.3, z=(-1.0, 0.4))
    assert uc.face_met(riser, np.array([0.0, 0.0, 0.45]))[0] == "column top"


def test_a_ring_sees_what_it_cuts():
    wall = Box(center=(0.0, 0.0, 0.5), size=(4.0, 0.3, 1.0))
    assert uc.in_ring_plane(wall, 0.9) and not uc.in_ring_plane(wall, 1.05)
    pipe = Pipe(start=(-2.0, 1.0, 1.5), end=(2.0, 1.0, 1.5), radius=0.1)
    assert uc.in_ring_plane(pipe, 1.55) and not uc.in_ring_plane(pipe, 1.65)


def test_the_line_altitude_is_the_start_to_target_line_at_the_contacts_horizontal_place():
    scn = load_scenario("env1")
    a, b = (np.asarray(v) for v in (scn.tasks["air-water"].start, scn.tasks["air-water"].target))
    mid = (a + b) / 2 + np.array([0.0, 0.0, 0.7])  # 0.7 m above the line's midpoint
    assert uc.line_z_m(scn, "air-water", mid) == pytest.approx((a[2] + b[2]) / 2)
    assert uc.line_z_m(scn, "air-water", a + np.array([-(b - a)[0], -(b - a)[1], 0.0])) == pytest.approx(a[2])


def test_the_demonstrators_unseen_contact_in_proc500005_is_a_wall_top_under_its_level_flight(tmp_path):
    """Validation proc500005 air-water, trial seed 0 (docs/agents.md, "A wider teacher"): the
    vehicle flies level at the start's altitude onto a half wall whose top is under the ring."""
    path = [p for p in write_suite_scenarios("validation", tmp_path, count=6) if p.stem == "proc500005"][0]
    r = run_trial("bba-glide-wide", str(path), "air-water", 0, localization="ekf")
    assert "outside the ring's plane" in r.end
    c = uc.describe(load_scenario(path), "air-water", r.trajectory_m)
    assert c["face"] == "box top"
    assert 0.0 < c["over_face_m"] < uc.RING_ABOVE_CENTRE_M  # the top is between the hull's bottom and the ring
    assert abs(c["z_m"] - c["start_z_m"]) < 0.1 and abs(c["climb_last_5_steps_m"]) < 0.05
    assert c["seen_from_line"] and c["z_m"] - c["line_z_m"] > 1.0


def test_a_bad_variant_spec_is_a_one_line_error(capsys):
    with pytest.raises(SystemExit):
        uc.main(["--policy", "bba-glide-wide@nope=1"])
    assert "'nope=1' is not FIELD=VALUE of a number field of BbaParams" in capsys.readouterr().err
