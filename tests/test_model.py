"""The vehicle MJCF: generated from the one parameter source, menagerie-style sites, keyframe."""

import mujoco
import numpy as np
import pytest

from controllers.params import DEFAULT_VEHICLE
from sim.model import VEHICLE_XML, vehicle_xml


def test_committed_vehicle_file_is_current():
    assert VEHICLE_XML.read_text() == vehicle_xml(), "run `python -m sim.model` and commit"


def test_vehicle_model_sites_and_hover_keyframe():
    m = mujoco.MjModel.from_xml_path(str(VEHICLE_XML))
    for name in ("imu", "lidar", "sonar", "rotor0", "rotor1", "rotor2", "rotor3"):
        m.site(name)
    assert m.body("huauv").mass[0] == pytest.approx(DEFAULT_VEHICLE.mass_kg)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_step(m, d, 500)  # 1 s, in air, no medium forces in the bare model
    assert abs(d.qpos[2] - 1.0) < 1e-3
    np.testing.assert_allclose(d.qvel, 0.0, atol=1e-3)
