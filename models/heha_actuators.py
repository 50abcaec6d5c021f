"""The HEHA's actuators and sensors in the MjSpec: 4 + 4 position servos, the crutch tip
touch sensors, the IMU and the whole-body CoM (Sect. 3.1).

The exoskeleton's hips and knees are position servos that track the planned trajectory,
force-limited by the device's motors (``Exoskeleton.hip_torque_nm``, ``knee_torque_nm``). The
pilot's shoulder is a servo limited to a human shoulder's 60 N m, and the arm's reach a stiff
servo the arm law drives as a force source (``crutch_pilot.py``), its push capped by the
patient's strength (``Patient.arm_push_fraction``). Every servo has a force limit.
"""

from __future__ import annotations

import mujoco

from exogait.models.heha_geometry import SIDES
from exogait.models.patient import Exoskeleton, Patient

HIP_KP, HIP_KV = 1500.0, 80.0  # N m / rad, N m s / rad
KNEE_KP, KNEE_KV = 1500.0, 80.0
SHOULDER_KP, SHOULDER_KV = 6000.0, 250.0
SHOULDER_TORQUE_NM = 60.0
"""A human shoulder's strength in flexion/extension with the arm forward, N m: about 60 N m
(the issue's human limit); the arm law's shoulder holds the trunk within it."""
REACH_KP, REACH_KV = 30000.0, 1500.0  # N / m, N s / m: an extended arm on a crutch


def add_actuators_and_sensors(spec: mujoco.MjSpec, patient: Patient, exo: Exoskeleton) -> None:
    """Per side the hip, knee, shoulder and reach servos and the crutch force (touch) sensor,
    then the IMU's orientation and the trunk subtree's CoM."""
    servos = {
        "hip": (HIP_KP, HIP_KV, exo.hip_torque_nm),
        "knee": (KNEE_KP, KNEE_KV, exo.knee_torque_nm),
        "shoulder": (SHOULDER_KP, SHOULDER_KV, SHOULDER_TORQUE_NM),
    }
    push_n = patient.arm_push_fraction * patient.mass_kg * 9.81
    for side in SIDES:
        for joint, (kp, kv, limit) in servos.items():
            act = spec.add_actuator(
                name=f"{joint}_{side}", target=f"{joint}_{side}", trntype=mujoco.mjtTrn.mjTRN_JOINT
            )
            act.set_to_position(kp=kp, kv=kv)
            act.forcelimited = True
            act.forcerange = [-limit, limit]
        act = spec.add_actuator(
            name=f"reach_{side}", target=f"reach_{side}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.set_to_position(kp=REACH_KP, kv=REACH_KV)
        act.forcelimited = True
        # Positive force extends the arm: it pushes the crutch into the ground. Pulling back is
        # only needed to lift the crutch, which takes little force.
        act.forcerange = [-0.25 * push_n, push_n]
        spec.add_sensor(
            name=f"crutch_force_{side}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"tip_{side}",
        )
    spec.add_sensor(
        name="imu_quat",
        type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="imu",
    )
    spec.add_sensor(
        name="com",
        type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname="trunk",
    )
