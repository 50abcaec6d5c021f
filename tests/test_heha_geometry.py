"""The HEHA's segment lengths per patient (Winter's fractions or measured) and its crutch."""

import math

import pytest

from exogait.models.heha_geometry import CRUTCH_SPLAY_RAD, SIDE_SIGN, SIDES, geometry_of
from exogait.models.patient import Patient


def test_the_crutch_reaches_0_3_m_ahead_of_the_ankles_when_standing() -> None:
    """geometry_of: the rest length puts the tip on flat ground 0.3 m ahead of the ankles with
    the knees slightly bent (hip at 0.99 of leg length), splayed by ``CRUTCH_SPLAY_RAD``."""
    geo = geometry_of(Patient(height_m=1.70))
    drop = geo.ankle_height + 0.99 * geo.leg_length + geo.shoulder_z
    assert geo.crutch_rest_length * math.cos(CRUTCH_SPLAY_RAD) == pytest.approx(
        math.hypot(0.3, drop), rel=1e-12
    )
    assert geo.crutch_splay == CRUTCH_SPLAY_RAD
    assert geo.leg_length == geo.thigh + geo.shank
    assert 0.0 < geo.hip_y < geo.shoulder_y  # the shoulders are wider than the hips


def test_sides_right_then_left_with_y_to_the_left() -> None:
    assert SIDES == ("r", "l")
    assert (SIDE_SIGN["r"], SIDE_SIGN["l"]) == (-1.0, 1.0)


def test_segments_follow_winter_and_overrides() -> None:
    geo = geometry_of(Patient(height_m=1.80))
    assert geo.thigh == pytest.approx(0.245 * 1.80)
    assert geo.shank == pytest.approx(0.246 * 1.80)
    geo = geometry_of(Patient(height_m=1.80, thigh_length_m=0.40, shank_length_m=0.42))
    assert (geo.thigh, geo.shank) == (0.40, 0.42)
