"""The HEHA's bodies in the MjSpec, by body part: the trunk, each leg, each arm with its crutch.

The joints are those listed in ``heha.py``. Masses are Winter's fractions of the patient's
mass plus the exoskeleton's segments (``patient.py``), placed as explicit inertials (kg, m,
kg m^2); the geoms only give the contacts and the picture, and every robot geom touches the
ground and nothing else. The sites are the IMU, the ankles and the crutch tips (whose larger
site carries the touch sensor of ``heha_actuators.py``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from exogait.models.heha_geometry import CRUTCH_SPLAY_RAD, SIDE_SIGN, Geometry
from exogait.models.patient import (
    ARM_MASS_FRACTION,
    FOOT_MASS_FRACTION,
    SHANK_COM_PROXIMAL,
    SHANK_MASS_FRACTION,
    THIGH_COM_PROXIMAL,
    THIGH_MASS_FRACTION,
    TRUNK_HEAD_NECK_COM_FROM_HIP,
    TRUNK_HEAD_NECK_MASS_FRACTION,
    Exoskeleton,
    Patient,
)

ANKLE_STIFFNESS, ANKLE_DAMPING = 20.0, 2.0  # N m / rad, N m s / rad: passive orthosis
ANKLE_SPRINGREF_RAD = math.radians(37.0)
"""Rest angle of the passive ankle, dorsiflexed: a dorsiflexion-assist orthosis holds the foot
of a paralysed leg toe-up, so it clears the ground when the knee bends in swing. At a smaller
rest angle the toe of the model's swing foot drags mid-swing."""
ANKLE_RANGE_RAD = math.radians(45.0)
"""Range of the passive ankle. Leaning forward on a 12 deg slope with the knees bent needs
about 40 deg of dorsiflexion; a narrower stop would push the body back down the slope."""
CRUTCH_TIP_RADIUS_M = 0.02
REACH_RANGE_M = 0.35
FOOT_WIDTH_M = 0.11  # exoskeleton foot plate
FOOT_THICKNESS_M = 0.02
JOINT_ARMATURE = 0.02


def _rod_inertia(mass: float, length: float, radius: float) -> list[float]:
    """Principal inertia of a solid cylinder along z: [Ixx, Iyy, Izz]."""
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return [transverse, transverse, 0.5 * mass * radius**2]


def add_geom(body: mujoco.MjsBody, friction: list[float], **kw) -> mujoco.MjsGeom:
    """A robot geom: it touches the ground but never another robot geom; massless (the
    body's mass comes from its inertial)."""
    g = body.add_geom(friction=friction, density=0.0, **kw)
    g.contype, g.conaffinity = 2, 1
    return g


def add_trunk(
    spec: mujoco.MjSpec, geo: Geometry, patient: Patient, exo: Exoskeleton, friction: list[float]
) -> mujoco.MjsBody:
    """The free-floating trunk with the pelvis frame's mass at the hip joints (z = 0)."""
    m_body = patient.mass_kg
    trunk = spec.worldbody.add_body(name="trunk", pos=[0, 0, 1.0])
    trunk.add_freejoint(name="root")
    # The patient's trunk, head and neck (the arms are bodies of their own) and the
    # exoskeleton's pelvis frame, whose mass sits at the hip joints (z = 0).
    patient_trunk_kg = TRUNK_HEAD_NECK_MASS_FRACTION * m_body
    trunk_mass = patient_trunk_kg + exo.pelvis_kg
    trunk_com_z = patient_trunk_kg * TRUNK_HEAD_NECK_COM_FROM_HIP * geo.shoulder_z / trunk_mass
    trunk.explicitinertial = True
    trunk.mass = trunk_mass
    trunk.ipos = [0.0, 0.0, trunk_com_z]
    trunk.inertia = [trunk_mass * 0.03, trunk_mass * 0.025, trunk_mass * 0.012]
    pelvis_size = [0.1, geo.hip_y + 0.07, 0.07]
    add_geom(trunk, friction, name="pelvis", type=mujoco.mjtGeom.mjGEOM_BOX, size=pelvis_size)
    add_geom(
        trunk,
        friction,
        name="torso",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0.1, 0, 0, geo.shoulder_z - 0.02],
        size=[0.13, 0, 0],
        rgba=[0.3, 0.45, 0.7, 1],
    )
    add_geom(
        trunk,
        friction,
        name="head",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, geo.shoulder_z + 0.16],
        size=[0.1, 0, 0],
        rgba=[0.9, 0.75, 0.6, 1],
    )
    trunk.add_site(name="imu", pos=[0, 0, 0.25])
    return trunk


def _leg_segment(
    parent: mujoco.MjsBody,
    friction: list[float],
    name: str,
    pos: tuple[float, float, float],
    joint: tuple[str, tuple[float, float, float], tuple[float, float]],
    length: float,
    mass: float,
    com_fraction: float,
    radius: float,
    clearance: float,
) -> mujoco.MjsBody:
    """A thigh or shank: hinge at the top, rod inertia, a capsule ending short of the joint
    below by ``clearance`` (m) so that the capsule never touches the ground first."""
    joint_name, axis, limits = joint
    body = parent.add_body(name=name, pos=list(pos))
    body.add_joint(
        name=joint_name,
        axis=list(axis),
        range=list(limits),
        armature=JOINT_ARMATURE,
        damping=2.0,
    )
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [0, 0, -com_fraction * length]
    body.inertia = _rod_inertia(mass, length, radius)
    add_geom(
        body,
        friction,
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -length + clearance],
        size=[radius, 0, 0],
        rgba=[0.75, 0.75, 0.78, 1],
    )
    return body


def add_leg(
    trunk: mujoco.MjsBody,
    side: str,
    geo: Geometry,
    patient: Patient,
    exo: Exoskeleton,
    friction: list[float],
) -> None:
    """Thigh, shank and foot of one side, with the hip, knee and passive ankle joints and the
    ankle site."""
    m_body = patient.mass_kg
    sign = SIDE_SIGN[side]
    thigh = _leg_segment(
        trunk,
        friction,
        f"thigh_{side}",
        (0, sign * geo.hip_y, 0),
        joint=(f"hip_{side}", (0, -1, 0), (-0.6, 1.9)),
        length=geo.thigh,
        mass=THIGH_MASS_FRACTION * m_body + exo.thigh_kg,
        com_fraction=THIGH_COM_PROXIMAL,
        radius=0.06,
        clearance=0.04,
    )
    shank = _leg_segment(
        thigh,
        friction,
        f"shank_{side}",
        (0, 0, -geo.thigh),
        joint=(f"knee_{side}", (0, 1, 0), (0.0, 2.0)),
        length=geo.shank,
        mass=SHANK_MASS_FRACTION * m_body + exo.shank_kg,
        com_fraction=SHANK_COM_PROXIMAL,
        radius=0.045,
        clearance=0.07,
    )
    foot_mass = FOOT_MASS_FRACTION * m_body + exo.foot_kg
    foot = shank.add_body(name=f"foot_{side}", pos=[0, 0, -geo.shank])
    foot.add_joint(
        name=f"ankle_{side}",
        axis=[0, -1, 0],
        range=[-ANKLE_RANGE_RAD, ANKLE_RANGE_RAD],
        stiffness=ANKLE_STIFFNESS,
        springref=ANKLE_SPRINGREF_RAD,
        damping=ANKLE_DAMPING,
        armature=JOINT_ARMATURE,
    )
    foot.explicitinertial = True
    foot.mass = foot_mass
    foot.ipos = [0.25 * geo.foot_length, 0, -0.6 * geo.ankle_height]
    foot.inertia = [foot_mass * 0.002, foot_mass * 0.006, foot_mass * 0.006]
    add_geom(
        foot,
        friction,
        name=f"foot_{side}",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.25 * geo.foot_length, 0, -geo.ankle_height + FOOT_THICKNESS_M / 2],
        size=[geo.foot_length / 2, FOOT_WIDTH_M / 2, FOOT_THICKNESS_M / 2],
        rgba=[0.2, 0.2, 0.22, 1],
    )
    foot.add_site(name=f"ankle_{side}", pos=[0, 0, 0])


def add_arm_and_crutch(
    trunk: mujoco.MjsBody,
    side: str,
    geo: Geometry,
    patient: Patient,
    exo: Exoskeleton,
    friction: list[float],
) -> None:
    """The arm of one side on its shoulder hinge and the crutch on its reach joint, with the
    crutch tip's geom and its (larger) sensor site."""
    sign = SIDE_SIGN[side]
    # Arm and crutch: the direction from shoulder to tip at a zero shoulder angle.
    d = np.array([0.0, sign * math.sin(CRUTCH_SPLAY_RAD), -math.cos(CRUTCH_SPLAY_RAD)])
    arm_mass = ARM_MASS_FRACTION * patient.mass_kg
    arm = trunk.add_body(name=f"arm_{side}", pos=[0, sign * geo.shoulder_y, geo.shoulder_z])
    arm.add_joint(
        name=f"shoulder_{side}",
        axis=[0, -1, 0],
        range=[-0.8, 1.2],
        armature=JOINT_ARMATURE,
        damping=1.0,
    )
    arm.explicitinertial = True
    arm.mass = arm_mass
    arm.ipos = (0.25 * d).tolist()
    arm.inertia = [arm_mass * 0.03, arm_mass * 0.03, arm_mass * 0.002]
    add_geom(
        arm,
        friction,
        name=f"arm_{side}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, *(0.55 * d)],
        size=[0.04, 0, 0],
        rgba=[0.9, 0.75, 0.6, 1],
    )
    crutch = arm.add_body(name=f"crutch_{side}")
    crutch.add_joint(
        name=f"reach_{side}",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=d.tolist(),
        range=[-REACH_RANGE_M, REACH_RANGE_M],
        armature=0.5,
        damping=5.0,
    )
    tip = geo.crutch_rest_length * d
    crutch.explicitinertial = True
    crutch.mass = exo.crutch_kg
    crutch.ipos = (0.7 * geo.crutch_rest_length * d).tolist()
    crutch.inertia = [exo.crutch_kg * 0.08, exo.crutch_kg * 0.08, exo.crutch_kg * 1e-4]
    add_geom(
        crutch,
        friction,
        name=f"crutch_{side}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[*(0.5 * d), *(tip - 0.05 * d)],
        size=[0.014, 0, 0],
        rgba=[0.6, 0.6, 0.65, 1],
    )
    add_geom(
        crutch,
        friction,
        name=f"tip_{side}",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=tip.tolist(),
        size=[CRUTCH_TIP_RADIUS_M, 0, 0],
        rgba=[0.1, 0.1, 0.1, 1],
    )
    crutch.add_site(
        name=f"tip_{side}",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=tip.tolist(),
        size=[CRUTCH_TIP_RADIUS_M + 0.01, 0, 0],
    )
