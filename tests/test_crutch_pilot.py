"""The pilot's crutches: the arm law by hand (a planted crutch always pushes, within the
patient's strength), a moved crutch lifts, swings, plants."""

import math

import pytest

from exogait.models.crutch_pilot import (
    ARM_STIFFNESS_N_M,
    BALANCE_OMEGA,
    CRUTCH_CONTACT_N,
    CRUTCH_LIFT_M,
    CRUTCH_MIN_PUSH_N,
    CRUTCH_MOVE_S,
    CRUTCH_PRELOAD_M,
    GRAVITY_M_S2,
    RELIEF_FROM,
    CrutchState,
    arm_push_n,
    intended_push_n,
    knee_lever_m,
    knee_relief_n,
    moving_crutch_targets,
    planted_crutch_pose,
    push_lever,
    reach_target_for_push,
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


def test_a_planted_crutch_points_from_the_planned_shoulder_at_its_tip() -> None:
    c = CrutchState(planted=True, tip=(0.45, 0.0))
    pelvis = (0.05, 0.9)
    pose = crutch_ik((pelvis[0], pelvis[1] + GEO.shoulder_z), c.tip, 0.0, GEO.crutch_splay)
    assert planted_crutch_pose(GEO, c, pelvis) == (pose.shoulder, pose.length)


def test_the_push_lever_is_the_moment_of_a_unit_push_about_the_pivot() -> None:
    # A vertical crutch 0.4 m ahead of the pivot: a unit push up turns the body back by 0.4 m.
    assert push_lever((0.4, 0.0), (0.4, 1.4), (0.0, 0.0)) == pytest.approx(0.4, abs=1e-12)
    # Inclined towards the shoulder, from a tip 0.1 m higher than the pivot (uphill): less.
    lam = push_lever((0.4, 0.1), (0.0, 1.5), (0.0, 0.0))
    ux, uz = -0.4 / math.hypot(0.4, 1.4), 1.4 / math.hypot(0.4, 1.4)
    assert lam == pytest.approx(0.4 * uz - 0.1 * ux, abs=1e-12)


def test_the_intended_push_holds_the_planned_lean_and_balances_the_error() -> None:
    mass, com, pivot, lever = 97.0, (0.08, 0.85), (0.0, 0.0), 0.8
    statics = intended_push_n(mass, com, pivot, 0.0, 0.0, lever)
    assert statics == pytest.approx(mass * GRAVITY_M_S2 * 0.08 / lever, rel=1e-12)
    ahead = intended_push_n(mass, com, pivot, 0.01, 0.02, lever)  # ahead of plan, moving on
    balance = mass * 0.85 * (BALANCE_OMEGA**2 * 0.01 + 2 * BALANCE_OMEGA * 0.02) / lever
    assert ahead == pytest.approx(statics + balance, rel=1e-12)


def test_the_knees_relief_is_their_demand_beyond_the_threshold_over_their_lever() -> None:
    thigh, shank = GEO.thigh, GEO.shank
    straight, bent = knee_lever_m(thigh, shank, 0.0), knee_lever_m(thigh, shank, 0.6)
    r = math.sqrt(thigh**2 + shank**2 + 2 * thigh * shank * math.cos(0.6))
    assert bent == pytest.approx(thigh * shank * math.sin(0.6) / r, rel=1e-12)
    assert straight == 0.02  # a straight knee carries its load on the bones: the floor
    assert knee_relief_n(RELIEF_FROM * 90.0 - 1.0, 90.0, bent) == 0.0  # within its share
    assert knee_relief_n(-100.0, 90.0, bent) == pytest.approx((100.0 - 72.0) / bent)


def test_an_arm_always_pushes_within_the_patients_strength() -> None:
    most = 0.6 * 75.0 * GRAVITY_M_S2
    assert arm_push_n(-50.0, 0.0, 0.0, most) == CRUTCH_MIN_PUSH_N  # never less: tips stay down
    assert arm_push_n(100.0, 20.0, 0.01, most) == pytest.approx(
        100.0 + 20.0 + ARM_STIFFNESS_N_M * 0.01
    )
    assert arm_push_n(900.0, 0.0, 0.0, most) == most  # never more than the arm can
    push = arm_push_n(150.0, 0.0, 0.0, most)
    assert reach_target_for_push(0.02, push) == pytest.approx(0.02 + push / REACH_KP)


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
