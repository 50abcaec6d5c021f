"""The HEHA's bodies: Winter's masses in the right places, and which geoms may touch."""

import mujoco
import numpy as np
import pytest

from exogait.models.heha import build
from exogait.models.heha_bodies import ANKLE_SPRINGREF_RAD, ANKLE_STIFFNESS, JOINT_ARMATURE
from exogait.models.patient import Exoskeleton, Patient, Terrain


def test_robot_geoms_touch_the_ground_and_never_each_other() -> None:
    heha = build(Patient(), Terrain(6.0))
    m = heha.model
    for g in range(m.ngeom):
        if g == heha.ground_geom:
            assert (m.geom_contype[g], m.geom_conaffinity[g]) == (1, 2)
        else:
            assert (m.geom_contype[g], m.geom_conaffinity[g]) == (2, 1)
            # robot with robot: 2 & 1 == 0, so MuJoCo never makes the contact
            assert m.geom_contype[g] & m.geom_conaffinity[g] == 0


def test_the_ankle_is_a_passive_spring_towards_dorsiflexion() -> None:
    heha = build(Patient(), Terrain(0.0))
    m = heha.model
    for side in ("r", "l"):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"ankle_{side}")
        assert m.jnt_stiffness[j] == ANKLE_STIFFNESS
        assert m.qpos_spring[m.jnt_qposadr[j]] == pytest.approx(ANKLE_SPRINGREF_RAD)
        assert m.dof_armature[m.jnt_dofadr[j]] == JOINT_ARMATURE
    assert np.all(m.geom_rgba[:, 3] > 0)  # every geom is drawn
    assert heha.exoskeleton == Exoskeleton()


def test_head_arms_and_trunk_centre_of_mass_is_winters() -> None:
    """Winter's head-arms-trunk (HAT) centre of mass lies 0.626 of the hip-to-shoulder
    distance up from the hip. Our trunk (torso, head, neck) and arms are separate bodies with
    their own table values: together, arms hanging, they must land there. (An earlier model
    read 0.626 down from the shoulder: this CoM was 14 cm too low, the whole HEHA's 6 cm.)"""
    light = Exoskeleton(pelvis_kg=1e-6, crutch_kg=1e-6)  # the patient's own masses only
    heha = build(Patient(), Terrain(0.0), light)
    m = heha.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # qpos0: standing, arms hanging (shoulders at 0)
    assert d.qpos[heha.qpos_adr["shoulder_r"]] == 0.0
    hat = [heha.body["trunk"], heha.body["arm_r"], heha.body["arm_l"]]
    com_z = np.average(d.xipos[hat, 2], weights=m.body_mass[hat])
    hip_z = d.xpos[heha.body["trunk"], 2]
    fraction = (com_z - hip_z) / heha.geometry.shoulder_z
    assert fraction == pytest.approx(0.626, abs=0.02)
    assert m.body_mass[hat].sum() == pytest.approx(0.678 * 75.0, rel=1e-6)
