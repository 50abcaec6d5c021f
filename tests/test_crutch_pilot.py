"""The pilot's crutches: a planted crutch always pushes, a moved crutch lifts, swings, plants."""

import pytest

from exogait.models.crutch_pilot import (
    CRUTCH_CONTACT_N,
    CRUTCH_LIFT_M,
    CRUTCH_MIN_PUSH_N,
    CRUTCH_MOVE_S,
    CRUTCH_PRELOAD_M,
    CrutchState,
    moving_crutch_targets,
    planted_crutch_targets,
    smooth,
)
from exogait.models.heha_actuators import REACH_KP
from exogait.models.heha_geometry import geometry_of
from exogait.models.ik import crutch_ik
from exogait.models.patient import Patient
from exogait.models.sensing import Sensors

GEO = geometry_of(Patient())


def sensors(force_n: float = 0.0) -> Sensors:
    """Sensor samples with the right shoulder at (0, 1.4) m and the right tip at (0.4, 0.01)."""
    both = {"r": (0.0, 0.0), "l": (0.0, 0.0)}
    return Sensors(
        pelvis=(0.0, 0.9),
        pitch=0.0,
        roll=0.0,
        com=(0.0, 0.8),
        ankle=both,
        shoulder={"r": (0.0, 1.4), "l": (0.0, 1.4)},
        tip={"r": (0.4, 0.01), "l": (0.3, 0.0)},
        crutch_force={"r": force_n, "l": 0.0},
        reach={"r": 0.0, "l": 0.0},
        shoulder_angle={"r": 0.1, "l": 0.1},
    )


def test_smooth_is_minimum_jerk_and_clamped() -> None:
    assert (smooth(-1.0), smooth(0.0), smooth(0.5), smooth(1.0), smooth(2.0)) == (
        0.0,
        0.0,
        0.5,
        1.0,
        1.0,
    )
    h = 1e-6  # zero velocity at both ends
    assert smooth(h) / h < 1e-9 and (1.0 - smooth(1.0 - h)) / h < 1e-9
    assert smooth(0.25) == pytest.approx(0.103515625, abs=1e-15)  # 10 s^3 - 15 s^4 + 6 s^5


def test_a_planted_crutch_follows_the_plan_and_never_pushes_less_than_the_least() -> None:
    c = CrutchState(planted=True, tip=(0.45, 0.0))
    pelvis = (0.05, 0.9)
    pose = crutch_ik((pelvis[0], pelvis[1] + GEO.shoulder_z), c.tip, 0.0, GEO.crutch_splay)
    planned = pose.length - GEO.crutch_rest_length + CRUTCH_PRELOAD_M
    shoulder, reach, follows_plan = planted_crutch_targets(GEO, c, planned - 0.01, pelvis)
    assert (shoulder, reach, follows_plan) == (pose.shoulder, planned, True)
    # An arm already further out than the plan: the pilot keeps the least push on it.
    measured = planned + 0.02
    shoulder, reach, follows_plan = planted_crutch_targets(GEO, c, measured, pelvis)
    assert shoulder == pose.shoulder and not follows_plan
    assert reach == measured + CRUTCH_MIN_PUSH_N / REACH_KP


def test_a_moved_crutch_lifts_swings_forward_and_lowers() -> None:
    s = sensors()
    c = CrutchState(planted=False, hold_reach=0.02, start_shoulder=0.1, target_tip=(0.8, 0.05))
    aim = crutch_ik(s.shoulder["r"], c.target_tip, s.pitch, GEO.crutch_splay)
    lifted = aim.length - GEO.crutch_rest_length - CRUTCH_LIFT_M
    assert moving_crutch_targets(GEO, c, s, "r", 0.0) == (0.1, 0.02)
    shoulder, reach = moving_crutch_targets(GEO, c, s, "r", 0.25 * CRUTCH_MOVE_S - 1e-9)
    assert shoulder == 0.1 and reach == pytest.approx(0.02 - CRUTCH_LIFT_M, abs=1e-9)
    shoulder, reach = moving_crutch_targets(GEO, c, s, "r", 0.7 * CRUTCH_MOVE_S - 1e-9)
    assert shoulder == pytest.approx(aim.shoulder, abs=1e-9) and reach == lifted
    shoulder, reach = moving_crutch_targets(GEO, c, s, "r", CRUTCH_MOVE_S)
    assert shoulder == aim.shoulder
    assert reach == pytest.approx(lifted + CRUTCH_LIFT_M + CRUTCH_PRELOAD_M, abs=1e-12)
    assert not c.planted  # no force on the tip: not planted by the move itself


def test_a_lowering_crutch_is_planted_where_its_tip_touches() -> None:
    c = CrutchState(planted=False, target_tip=(0.8, 0.05))
    lowering = 0.9 * CRUTCH_MOVE_S
    moving_crutch_targets(GEO, c, sensors(force_n=CRUTCH_CONTACT_N), "r", lowering)
    assert not c.planted  # the force must exceed the contact threshold
    touching = sensors(force_n=CRUTCH_CONTACT_N + 1.0)
    moving_crutch_targets(GEO, c, touching, "r", 0.5 * CRUTCH_MOVE_S)
    assert not c.planted  # still swinging: a touch does not plant it
    moving_crutch_targets(GEO, c, touching, "r", 0.72 * CRUTCH_MOVE_S)
    assert not c.planted  # only just lowering (under 30 % of the way down)
    moving_crutch_targets(GEO, c, touching, "r", lowering)
    assert c.planted and c.tip == (0.4, 0.01)
