"""The HEHA's servos and sensors: gains, force limits (the patient's strength), sensor sites."""

import mujoco
import pytest

from exogait.models.heha import build
from exogait.models.heha_actuators import (
    HIP_KP,
    HIP_KV,
    KNEE_KP,
    REACH_KP,
    REACH_KV,
    SHOULDER_KP,
    SHOULDER_TORQUE_NM,
)
from exogait.models.patient import Exoskeleton, Patient, Terrain


def test_servos_have_their_gains_and_force_limits() -> None:
    patient = Patient(mass_kg=80.0)
    heha = build(patient, Terrain(6.0))
    m = heha.model
    exo = Exoskeleton()
    push_n = patient.arm_push_fraction * 80.0 * 9.81
    expected = {
        "hip": (HIP_KP, exo.hip_torque_nm, exo.hip_torque_nm),
        "knee": (KNEE_KP, exo.knee_torque_nm, exo.knee_torque_nm),
        "shoulder": (SHOULDER_KP, SHOULDER_TORQUE_NM, SHOULDER_TORQUE_NM),
        "reach": (REACH_KP, 0.25 * push_n, push_n),  # pushes hard, pulls back lightly
    }
    for side in ("r", "l"):
        for joint, (kp, pull, push) in expected.items():
            a = heha.actuator[f"{joint}_{side}"]
            assert m.actuator_gainprm[a, 0] == kp
            assert m.actuator_forcelimited[a]
            assert list(m.actuator_forcerange[a]) == pytest.approx([-pull, push], rel=1e-12)
    reach = heha.actuator["reach_r"]
    assert -m.actuator_biasprm[reach, 2] == REACH_KV
    assert -m.actuator_biasprm[heha.actuator["hip_l"], 2] == HIP_KV


def test_sensors_sit_on_the_crutch_tips_the_imu_and_the_trunk() -> None:
    m = build(Patient(), Terrain(0.0)).model

    def sensor(name: str) -> tuple[int, str]:
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
        obj = mujoco.mjtObj.mjOBJ_BODY if name == "com" else mujoco.mjtObj.mjOBJ_SITE
        return int(m.sensor_type[i]), mujoco.mj_id2name(m, obj, m.sensor_objid[i])

    touch, quat = int(mujoco.mjtSensor.mjSENS_TOUCH), int(mujoco.mjtSensor.mjSENS_FRAMEQUAT)
    assert sensor("crutch_force_r") == (touch, "tip_r")
    assert sensor("crutch_force_l") == (touch, "tip_l")
    assert sensor("imu_quat") == (quat, "imu")
    assert sensor("com") == (int(mujoco.mjtSensor.mjSENS_SUBTREECOM), "trunk")
