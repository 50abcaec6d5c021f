"""The human-exoskeleton hybrid agent (HEHA) as a per-patient MuJoCo model, built with MjSpec.

The HEHA is the paper's quadruped (Sect. 2.1.1 and 3.1): two exoskeleton legs and two crutches
as "front legs". Its joints:

- a free-floating trunk (the patient's torso, head and neck, and the exoskeleton's pelvis
  frame and back pack, whose mass is lumped at the hip joints), with an IMU (orientation) and
  the whole-body CoM as sensors;
- per leg: an active hip and knee (exoskeleton motors, position servos) and a passive ankle
  (a light spring to neutral, as on exoskeletons with passive ankle orthoses);
- per crutch: an active shoulder hinge that swings the arm-and-crutch forward and back, and an
  active prismatic "reach" along the crutch (elbow extension and hand push) whose force limit
  is the patient's arm strength. A touch sensor at each crutch tip measures the ground
  reaction force.

That is 4 + 4 active DOF and 2 passive ones, as in the paper's model (Sect. 3.1). All axes
are in the sagittal plane (about y): hips and shoulders positive forward (flexion), knees
positive in flexion, ankles positive in dorsiflexion (toe up).

The ground is an infinite plane rising along +x at the slope angle; the HEHA starts standing
on it, so every step is on the slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from exogait.models.patient import (
    ANKLE_HEIGHT_PER_H,
    ARM_MASS_FRACTION,
    FOOT_LENGTH_PER_H,
    FOOT_MASS_FRACTION,
    HIP_HEIGHT_PER_H,
    HIP_JOINT_SPACING_PER_H,
    SHANK_COM_PROXIMAL,
    SHANK_MASS_FRACTION,
    SHOULDER_HEIGHT_PER_H,
    SHOULDER_WIDTH_PER_H,
    THIGH_COM_PROXIMAL,
    THIGH_MASS_FRACTION,
    TRUNK_HEAD_NECK_COM_FROM_HIP,
    TRUNK_HEAD_NECK_MASS_FRACTION,
    Exoskeleton,
    Patient,
    Terrain,
)

TIMESTEP_S = 0.002
SIDES = ("r", "l")
SIDE_SIGN = {"r": -1.0, "l": 1.0}  # y is to the patient's left

# Servo gains. The exoskeleton's hips and knees are position servos that track the planned
# trajectory; the pilot holds a planted crutch firmly at the shoulder, and the arm's reach is a
# stiff spring whose push is capped by the patient's strength (Patient.arm_push_fraction).
HIP_KP, HIP_KV = 1500.0, 80.0  # N m / rad, N m s / rad
KNEE_KP, KNEE_KV = 1500.0, 80.0
SHOULDER_KP, SHOULDER_KV = 6000.0, 250.0
SHOULDER_TORQUE_NM = 150.0
REACH_KP, REACH_KV = 30000.0, 1500.0  # N / m, N s / m: an extended arm on a crutch
ANKLE_STIFFNESS, ANKLE_DAMPING = 20.0, 2.0  # N m / rad, N m s / rad: passive orthosis
ANKLE_SPRINGREF_RAD = math.radians(37.0)
"""Rest angle of the passive ankle, dorsiflexed: a dorsiflexion-assist orthosis holds the foot
of a paralysed leg toe-up, so it clears the ground when the knee bends in swing. At a smaller
rest angle the toe of the model's swing foot drags mid-swing."""
ANKLE_RANGE_RAD = math.radians(45.0)
"""Range of the passive ankle. Leaning forward on a 12 deg slope with the knees bent needs
about 40 deg of dorsiflexion; a narrower stop would push the body back down the slope."""
CRUTCH_SPLAY_RAD = math.radians(8.0)  # crutch tips a little outside the shoulders
CRUTCH_TIP_RADIUS_M = 0.02
REACH_RANGE_M = 0.35
FOOT_WIDTH_M = 0.11  # exoskeleton foot plate
FOOT_THICKNESS_M = 0.02
JOINT_ARMATURE = 0.02


@dataclass(frozen=True)
class Geometry:
    """Lengths of the built model, metres, in the trunk frame (origin midway between hips)."""

    thigh: float
    shank: float
    ankle_height: float
    foot_length: float
    hip_y: float
    shoulder_y: float
    shoulder_z: float
    crutch_rest_length: float
    crutch_splay: float = CRUTCH_SPLAY_RAD

    @property
    def leg_length(self) -> float:
        """Hip to ankle with the knee straight."""
        return self.thigh + self.shank


@dataclass
class HEHA:
    """A compiled HEHA model and the indices its controller and metrics need."""

    model: mujoco.MjModel
    patient: Patient
    exoskeleton: Exoskeleton
    terrain: Terrain
    geometry: Geometry
    qpos_adr: dict[str, int] = field(default_factory=dict)
    dof_adr: dict[str, int] = field(default_factory=dict)
    actuator: dict[str, int] = field(default_factory=dict)
    site: dict[str, int] = field(default_factory=dict)
    body: dict[str, int] = field(default_factory=dict)
    sensor_adr: dict[str, int] = field(default_factory=dict)
    foot_geoms: dict[str, int] = field(default_factory=dict)
    tip_geoms: dict[str, int] = field(default_factory=dict)
    ground_geom: int = 0
    probe: dict[str, tuple[int, int, int, int, int, int]] = field(default_factory=dict)
    """Per side, where the controller reads it each tick: ankle site, arm body, tip site,
    crutch force sensor address, reach and shoulder qpos addresses."""

    @property
    def total_mass_kg(self) -> float:
        """Mass of every body of the model: patient plus exoskeleton and crutches."""
        return float(np.sum(self.model.body_mass))

    @property
    def slope_rad(self) -> float:
        return math.radians(self.terrain.slope_deg)

    def ground_height(self, x: float) -> float:
        """Height of the slope surface at horizontal position x, metres."""
        return x * math.tan(self.slope_rad)


def _rod_inertia(mass: float, length: float, radius: float) -> list[float]:
    """Principal inertia of a solid cylinder along z: [Ixx, Iyy, Izz]."""
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return [transverse, transverse, 0.5 * mass * radius**2]


def geometry_of(patient: Patient) -> Geometry:
    """Segment geometry of a patient (Winter's fractions unless measured lengths are given)."""
    h = patient.height_m
    shoulder_z = (SHOULDER_HEIGHT_PER_H - HIP_HEIGHT_PER_H) * h
    ankle_height = ANKLE_HEIGHT_PER_H * h
    # The crutch's rest length puts its tip on flat ground 0.3 m ahead of the ankles when the
    # patient stands with the knees slightly bent, so the reach joint starts mid-range.
    standing_hip_z = ankle_height + 0.99 * (patient.thigh_m + patient.shank_m)
    drop = standing_hip_z + shoulder_z
    rest = math.hypot(0.3, drop) / math.cos(CRUTCH_SPLAY_RAD)
    return Geometry(
        thigh=patient.thigh_m,
        shank=patient.shank_m,
        ankle_height=ankle_height,
        foot_length=FOOT_LENGTH_PER_H * h,
        hip_y=0.5 * HIP_JOINT_SPACING_PER_H * h,
        shoulder_y=0.5 * SHOULDER_WIDTH_PER_H * h,
        shoulder_z=shoulder_z,
        crutch_rest_length=rest,
    )


def build_spec(
    patient: Patient, terrain: Terrain, exoskeleton: Exoskeleton | None = None
) -> tuple[mujoco.MjSpec, Geometry]:
    """The HEHA of one patient on one slope as an (uncompiled) MjSpec."""
    exo = exoskeleton or Exoskeleton()
    geo = geometry_of(patient)
    m_body = patient.mass_kg
    spec = mujoco.MjSpec()
    spec.modelname = "heha"
    spec.option.timestep = TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # A few solver iterations suffice for this contact set (feet, crutch tips); pyramidal
    # cones with a high impratio keep loaded contacts from creeping down the slope.
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = 10.0
    spec.option.iterations = 20
    spec.option.ls_iterations = 10
    spec.option.tolerance = 1e-6
    spec.compiler.degree = False
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720

    slope = math.radians(terrain.slope_deg)
    friction = [terrain.friction, 0.02, 0.002]
    ground = spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[30.0, 4.0, 0.1],
        quat=[math.cos(-slope / 2), 0.0, math.sin(-slope / 2), 0.0],
        friction=friction,
        rgba=[0.55, 0.6, 0.55, 1.0],
    )
    ground.contype, ground.conaffinity = 1, 2
    spec.worldbody.add_light(
        pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )

    def geom(body: mujoco.MjsBody, **kw) -> mujoco.MjsGeom:
        # Robot geoms touch the ground but never each other; their mass comes from inertials.
        g = body.add_geom(friction=friction, density=0.0, **kw)
        g.contype, g.conaffinity = 2, 1
        return g

    def leg_segment(
        parent: mujoco.MjsBody,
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
        geom(
            body,
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, 0, 0, -length + clearance],
            size=[radius, 0, 0],
            rgba=[0.75, 0.75, 0.78, 1],
        )
        return body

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
    geom(trunk, name="pelvis", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, geo.hip_y + 0.07, 0.07])
    geom(
        trunk,
        name="torso",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0.1, 0, 0, geo.shoulder_z - 0.02],
        size=[0.13, 0, 0],
        rgba=[0.3, 0.45, 0.7, 1],
    )
    geom(
        trunk,
        name="head",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, geo.shoulder_z + 0.16],
        size=[0.1, 0, 0],
        rgba=[0.9, 0.75, 0.6, 1],
    )
    trunk.add_site(name="imu", pos=[0, 0, 0.25])

    for side in SIDES:
        sign = SIDE_SIGN[side]
        thigh = leg_segment(
            trunk,
            f"thigh_{side}",
            (0, sign * geo.hip_y, 0),
            joint=(f"hip_{side}", (0, -1, 0), (-0.6, 1.9)),
            length=geo.thigh,
            mass=THIGH_MASS_FRACTION * m_body + exo.thigh_kg,
            com_fraction=THIGH_COM_PROXIMAL,
            radius=0.06,
            clearance=0.04,
        )
        shank = leg_segment(
            thigh,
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
        geom(
            foot,
            name=f"foot_{side}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[0.25 * geo.foot_length, 0, -geo.ankle_height + FOOT_THICKNESS_M / 2],
            size=[geo.foot_length / 2, FOOT_WIDTH_M / 2, FOOT_THICKNESS_M / 2],
            rgba=[0.2, 0.2, 0.22, 1],
        )
        foot.add_site(name=f"ankle_{side}", pos=[0, 0, 0])

        # Arm and crutch: the direction from shoulder to tip at a zero shoulder angle.
        d = np.array([0.0, sign * math.sin(CRUTCH_SPLAY_RAD), -math.cos(CRUTCH_SPLAY_RAD)])
        arm_mass = ARM_MASS_FRACTION * m_body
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
        geom(
            arm,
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
        geom(
            crutch,
            name=f"crutch_{side}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*(0.5 * d), *(tip - 0.05 * d)],
            size=[0.014, 0, 0],
            rgba=[0.6, 0.6, 0.65, 1],
        )
        geom(
            crutch,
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
    return spec, geo


def build(patient: Patient, terrain: Terrain, exoskeleton: Exoskeleton | None = None) -> HEHA:
    """Compile the HEHA of one patient on one slope and index what the controller uses."""
    exo = exoskeleton or Exoskeleton()
    spec, geo = build_spec(patient, terrain, exo)
    model = spec.compile()
    heha = HEHA(model=model, patient=patient, exoskeleton=exo, terrain=terrain, geometry=geo)
    for side in SIDES:
        for joint in ("hip", "knee", "ankle", "shoulder", "reach"):
            name = f"{joint}_{side}"
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            heha.qpos_adr[name] = int(model.jnt_qposadr[jid])
            heha.dof_adr[name] = int(model.jnt_dofadr[jid])
        for joint in ("hip", "knee", "shoulder", "reach"):
            name = f"{joint}_{side}"
            heha.actuator[name] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        for name in (f"ankle_{side}", f"tip_{side}"):
            heha.site[name] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        for name in (f"foot_{side}", f"arm_{side}", f"crutch_{side}"):
            heha.body[name] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        heha.foot_geoms[side] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"foot_{side}")
        heha.tip_geoms[side] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"tip_{side}")
    heha.body["trunk"] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    for name in ("crutch_force_r", "crutch_force_l", "imu_quat", "com"):
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        heha.sensor_adr[name] = int(model.sensor_adr[sid])
    heha.ground_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    for side in SIDES:
        heha.probe[side] = (
            heha.site[f"ankle_{side}"],
            heha.body[f"arm_{side}"],
            heha.site[f"tip_{side}"],
            heha.sensor_adr[f"crutch_force_{side}"],
            heha.qpos_adr[f"reach_{side}"],
            heha.qpos_adr[f"shoulder_{side}"],
        )
    return heha


def to_xml(patient: Patient, terrain: Terrain, exoskeleton: Exoskeleton | None = None) -> str:
    """The MJCF text of a patient's HEHA, for MuJoCo's own viewer."""
    spec, _ = build_spec(patient, terrain, exoskeleton)
    spec.compile()
    return spec.to_xml()
