"""Leg and crutch inverse kinematics round-trip through forward kinematics."""

import math

import pytest

from exogait.models.ik import ankle_position, crutch_ik, leg_ik


@pytest.mark.parametrize("pitch", [-0.2, 0.0, 0.3])
@pytest.mark.parametrize("target", [(0.1, -0.8), (-0.2, -0.75), (0.35, -0.6), (0.0, -0.5)])
def test_leg_ik_round_trip(target: tuple[float, float], pitch: float) -> None:
    hip = (0.3, 0.9)
    ankle = (hip[0] + target[0], hip[1] + target[1])
    angles = leg_ik(hip, ankle, 0.43, 0.43, pitch)
    assert angles.reached
    assert angles.knee > 0.0
    x, z = ankle_position(hip, angles.hip, angles.knee, 0.43, 0.43, pitch)
    assert x == pytest.approx(ankle[0], abs=1e-9)
    assert z == pytest.approx(ankle[1], abs=1e-9)


def test_leg_ik_out_of_reach_straightens_toward_target() -> None:
    angles = leg_ik((0.0, 1.0), (0.5, 0.0), 0.43, 0.43, 0.0)
    assert not angles.reached
    assert angles.knee == pytest.approx(math.pi - math.acos(1 - 2 * 0.999**2), abs=1e-6)
    x, z = ankle_position((0.0, 1.0), angles.hip, angles.knee, 0.43, 0.43, 0.0)
    assert math.atan2(x, 1.0 - z) == pytest.approx(math.atan2(0.5, 1.0), abs=1e-9)


def test_crutch_ik_points_at_the_tip() -> None:
    pose = crutch_ik((0.0, 1.4), (0.3, 0.0), 0.1, 0.0)
    assert pose.shoulder == pytest.approx(math.atan2(0.3, 1.4) + 0.1)
    assert pose.length == pytest.approx(math.hypot(0.3, 1.4))
