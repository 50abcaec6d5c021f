"""Falls and unstable steps: the criteria that end an episode, each on its own."""

import math

import mujoco
import pytest

from exogait.models.episode import heha_for, standing_pose
from exogait.models.falls import (
    LANDING_TOLERANCE_M,
    MAX_PITCH_DEG,
    MAX_ROLL_DEG,
    GroundContacts,
    fall_criterion,
    landing_shortfall,
    step_failure,
)
from exogait.models.patient import Patient
from exogait.models.sensing import read_sensors


@pytest.fixture(scope="module")
def standing():
    heha = heha_for(Patient(), 6.0)
    data = mujoco.MjData(heha.model)
    standing_pose(heha, data)
    return heha, data


def test_standing_is_no_fall_and_only_feet_and_tips_may_touch(standing) -> None:
    heha, data = standing
    s = read_sensors(heha, data)
    assert fall_criterion(heha, data, s, None) is None
    contacts = GroundContacts(heha)
    touching, bad = contacts.read(heha.model, data)
    assert bad is None and touching <= contacts.allowed
    assert contacts.allowed == set(heha.foot_geoms.values()) | set(heha.tip_geoms.values())
    assert fall_criterion(heha, data, s, "ground contact by thigh_r") == "ground contact by thigh_r"


def test_each_fall_criterion_fires(standing) -> None:
    heha, data = standing
    s = read_sensors(heha, data)
    just_past = math.radians(MAX_PITCH_DEG) + 1e-6
    pitched = fall_criterion(heha, data, type(s)(**{**vars(s), "pitch": -just_past}), None)
    assert pitched == "trunk pitch beyond 45 deg"
    rolled = type(s)(**{**vars(s), "roll": math.radians(MAX_ROLL_DEG) + 1e-6})
    assert fall_criterion(heha, data, rolled, None) == "trunk roll beyond 30 deg"
    low = type(s)(**{**vars(s), "pelvis": (s.pelvis[0], heha.ground_height(s.pelvis[0]) + 0.3)})
    assert fall_criterion(heha, data, low, None) == "pelvis too low"
    diverged = mujoco.MjData(heha.model)
    diverged.qvel[0] = math.nan
    assert fall_criterion(heha, diverged, s, None) == "simulation diverged"


def test_step_failure_names_why_a_step_is_not_stable() -> None:
    assert step_failure(0.30, 0.15, 0.0, True) is None
    assert step_failure(0.30, 0.15, LANDING_TOLERANCE_M, True) is None  # the limit is stable
    assert "behind the stance foot" in step_failure(0.15, 0.15, 0.0, True)
    assert step_failure(0.30, 0.15, 0.061, True) == "swing foot landed 6.1 cm from its goal"
    assert step_failure(0.30, 0.15, 0.0, False) == "support not re-established"
    # The order of the checks: behind first, then the landing error, then the support.
    assert "behind" in step_failure(0.10, 0.15, 0.2, False)
    assert "from its goal" in step_failure(0.30, 0.15, 0.2, False)


def test_landing_shortfall() -> None:
    tol = LANDING_TOLERANCE_M
    assert landing_shortfall(0.30, 0.15, 0.30) == 0.0
    assert landing_shortfall(0.30 - tol, 0.15, 0.30) == 0.0
    assert landing_shortfall(0.20, 0.15, 0.30) == pytest.approx(0.10 - tol)  # short
    assert landing_shortfall(0.45, 0.15, 0.30) == pytest.approx(0.15 - tol)  # long
    # a goal behind the stance foot: only just ahead of the stance foot is acceptable
    assert landing_shortfall(0.05, 0.15, -0.10) == pytest.approx(0.10)
    assert landing_shortfall(0.10, 0.15, -0.10) < landing_shortfall(0.05, 0.15, -0.10)
