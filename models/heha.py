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
on it, so every step is on the slope. The bodies are built in ``heha_bodies.py``, the servos
and sensors in ``heha_actuators.py``, from the segment lengths of ``heha_geometry.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from exogait.models.heha_actuators import add_actuators_and_sensors
from exogait.models.heha_bodies import add_arm_and_crutch, add_leg, add_trunk
from exogait.models.heha_geometry import SIDES, Geometry, geometry_of
from exogait.models.patient import Exoskeleton, Patient, Terrain

TIMESTEP_S = 0.002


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


def build_spec(
    patient: Patient, terrain: Terrain, exoskeleton: Exoskeleton | None = None
) -> tuple[mujoco.MjSpec, Geometry]:
    """The HEHA of one patient on one slope as an (uncompiled) MjSpec."""
    exo = exoskeleton or Exoskeleton()
    geo = geometry_of(patient)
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
    trunk = add_trunk(spec, geo, patient, exo, friction)
    for side in SIDES:
        add_leg(trunk, side, geo, patient, exo, friction)
        add_arm_and_crutch(trunk, side, geo, patient, exo, friction)
    add_actuators_and_sensors(spec, patient, exo)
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
