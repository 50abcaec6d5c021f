"""What the gait controller reads from the simulation at every control tick (sagittal plane).

The trunk's pitch and roll (the IMU), the whole-body CoM, and per side the ankle, shoulder and
crutch tip positions, the crutch tip's normal force and the arm's joint positions: what an
exoskeleton's sensors and the pilot's own sense of the crutches give, in metres, radians and
newtons. The episode's metrics and fall criteria read the same samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco

from exogait.models.heha import HEHA


@dataclass
class Sensors:
    """What the controller reads from the simulation at one tick (sagittal x, z in metres)."""

    pelvis: tuple[float, float]
    pitch: float
    roll: float
    com: tuple[float, float]
    ankle: dict[str, tuple[float, float]]
    shoulder: dict[str, tuple[float, float]]
    tip: dict[str, tuple[float, float]]
    crutch_force: dict[str, float]
    reach: dict[str, float]
    shoulder_angle: dict[str, float]


def trunk_pitch_roll(xmat: Sequence[float]) -> tuple[float, float]:
    """Pitch (forward positive) and roll of the trunk from its rotation matrix (9 values,
    row-major), radians."""
    up_x, up_y, up_z = xmat[2], xmat[5], xmat[8]
    return math.atan2(up_x, up_z), math.atan2(-up_y, up_z)


def read_sensors(heha: HEHA, data: mujoco.MjData) -> Sensors:
    """Sample the sensors and kinematics the controller and the metrics use.

    Runs every control tick, so it reads each MjData array once (``tolist``) and indexes the
    lists: a NumPy index per value would cost more than the physics between two ticks.
    """
    qpos = data.qpos.tolist()
    sites = data.site_xpos.tolist()
    bodies = data.xpos.tolist()
    sensordata = data.sensordata.tolist()
    pitch, roll = trunk_pitch_roll(data.xmat[heha.body["trunk"]].tolist())
    com_adr = heha.sensor_adr["com"]
    ankle, shoulder, tip, force, reach, shoulder_angle = {}, {}, {}, {}, {}, {}
    for side, (
        ankle_site,
        arm_body,
        tip_site,
        force_adr,
        reach_adr,
        shoulder_adr,
    ) in heha.probe.items():
        a = sites[ankle_site]
        ankle[side] = (a[0], a[2])
        b = bodies[arm_body]
        shoulder[side] = (b[0], b[2])
        p = sites[tip_site]
        tip[side] = (p[0], p[2])
        force[side] = sensordata[force_adr]
        reach[side] = qpos[reach_adr]
        shoulder_angle[side] = qpos[shoulder_adr]
    return Sensors(
        pelvis=(qpos[0], qpos[2]),
        pitch=pitch,
        roll=roll,
        com=(sensordata[com_adr], sensordata[com_adr + 2]),
        ankle=ankle,
        shoulder=shoulder,
        tip=tip,
        crutch_force=force,
        reach=reach,
        shoulder_angle=shoulder_angle,
    )
