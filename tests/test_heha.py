"""The per-patient HEHA model built with MjSpec."""

import math

import mujoco
import numpy as np
import pytest

from exogait.models.heha import build, to_xml
from exogait.models.patient import Exoskeleton, Patient, Terrain


@pytest.mark.parametrize(("mass", "height"), [(55.0, 1.55), (75.0, 1.75), (95.0, 1.90)])
def test_total_mass_is_patient_plus_exoskeleton(mass: float, height: float) -> None:
    heha = build(Patient(mass_kg=mass, height_m=height), Terrain(12.0))
    assert heha.total_mass_kg == pytest.approx(mass + Exoskeleton().total_kg, rel=1e-9)


def test_joints_actuators_and_sensors() -> None:
    heha = build(Patient(), Terrain(6.0))
    m = heha.model
    # free trunk (7) + hips, knees, ankles (6) + shoulders and reaches (4)
    assert (m.nq, m.nv, m.nu) == (17, 16, 8)
    actuated = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in m.actuator_trnid[:, 0]}
    assert actuated == {
        f"{j}_{s}" for j in ("hip", "knee", "shoulder", "reach") for s in ("r", "l")
    }
    ankle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "ankle_r")
    assert m.jnt_stiffness[ankle] > 0  # passive spring, no motor
    sensors = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(m.nsensor)}
    assert {"crutch_force_r", "crutch_force_l", "imu_quat", "com"} <= sensors
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_ground_is_the_slope() -> None:
    heha = build(Patient(), Terrain(12.0))
    normal = np.zeros(9)
    mujoco.mju_quat2Mat(normal, heha.model.geom_quat[heha.ground_geom])
    z_axis = normal.reshape(3, 3)[:, 2]
    assert math.degrees(math.acos(z_axis[2])) == pytest.approx(12.0)
    assert z_axis[0] < 0  # rises along +x
    assert heha.ground_height(1.0) == pytest.approx(math.tan(math.radians(12.0)))


def test_xml_round_trips_into_mujoco() -> None:
    xml = to_xml(Patient(mass_kg=80, height_m=1.8), Terrain(18.0))
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.nq == 17 and model.nu == 8
    assert float(np.sum(model.body_mass)) == pytest.approx(80 + Exoskeleton().total_kg)
