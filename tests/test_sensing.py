"""What the controller reads each tick: the samples match MuJoCo's own state."""

import math

import mujoco
import pytest

from exogait.models.episode import heha_for, standing_pose
from exogait.models.heha_geometry import SIDES
from exogait.models.patient import Patient
from exogait.models.sensing import read_sensors, trunk_pitch_roll


def rotation(axis: str, angle: float) -> list[float]:
    """A rotation matrix about x or y, row-major (9 values)."""
    c, s = math.cos(angle), math.sin(angle)
    if axis == "y":
        return [c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c]
    return [1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c]


@pytest.mark.parametrize("angle", [-0.6, -0.1, 0.0, 0.2, 0.7])
def test_pitch_and_roll_of_a_rotation(angle: float) -> None:
    pitch, roll = trunk_pitch_roll(rotation("y", angle))  # about y: forward pitch
    assert pitch == pytest.approx(angle, abs=1e-12) and roll == pytest.approx(0.0, abs=1e-12)
    pitch, roll = trunk_pitch_roll(rotation("x", angle))
    assert pitch == pytest.approx(0.0, abs=1e-12) and roll == pytest.approx(angle, abs=1e-12)


def test_samples_are_the_simulations_state() -> None:
    heha = heha_for(Patient(), 12.0)
    data = mujoco.MjData(heha.model)
    pelvis = standing_pose(heha, data)
    data.qpos[heha.qpos_adr["reach_l"]] += 0.01  # something to tell the sides apart
    mujoco.mj_forward(heha.model, data)
    s = read_sensors(heha, data)
    assert s.pelvis == pelvis
    assert s.pitch == pytest.approx(0.0, abs=1e-12) and s.roll == pytest.approx(0.0, abs=1e-12)
    com = data.subtree_com[heha.body["trunk"]]
    assert s.com == (com[0], com[2])
    for side in SIDES:
        ankle = data.site_xpos[heha.site[f"ankle_{side}"]]
        tip = data.site_xpos[heha.site[f"tip_{side}"]]
        shoulder = data.xpos[heha.body[f"arm_{side}"]]
        assert s.ankle[side] == (ankle[0], ankle[2])
        assert s.tip[side] == (tip[0], tip[2])
        assert s.shoulder[side] == (shoulder[0], shoulder[2])
        assert s.reach[side] == data.qpos[heha.qpos_adr[f"reach_{side}"]]
        assert s.shoulder_angle[side] == data.qpos[heha.qpos_adr[f"shoulder_{side}"]]
        assert s.crutch_force[side] == 0.0  # standing 2 mm above the ground: nothing touches
    assert s.reach["l"] == pytest.approx(s.reach["r"] + 0.01, abs=1e-12)
    assert s.tip["r"][0] == pytest.approx(0.45, abs=1e-9)  # standing_pose plants it there
    assert s.tip["l"][0] > s.tip["r"][0]  # the longer arm reaches further forward and down
