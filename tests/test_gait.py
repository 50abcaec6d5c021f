"""The goal model of eq. (1)-(2) and the demonstration swing."""

import math

import numpy as np
import pytest

from exogait.models.gait import (
    Z_COM_UNIT_PER_M,
    demo_swing_trajectory,
    fixed_step_goal,
    step_length,
    swing_goal,
)

# CoM height of a standing 1.75 m adult in the exoskeleton above the ankle, metres: the README's
# step-length table is computed for this value.
Z_COM_STANDING_M = 0.90


@pytest.mark.parametrize(
    ("k", "t", "g_expected_m"),
    [
        (2.0, 0.1, 0.1222),  # Table 2 case 1
        (1.74, 0.0, 0.0193),  # case 2: a 2 cm shuffle
        (1.23, -0.2, -0.1863),  # case 3: a backward step
        (1.0, 0.3, 0.3111),  # case 4: a long stride
        (1.53, 0.13, 0.1470),  # the paper's learned optimum
    ],
)
def test_paper_parameters_give_the_readme_step_lengths(k, t, g_expected_m) -> None:
    assert step_length(k, t, Z_COM_STANDING_M) == pytest.approx(g_expected_m, abs=5e-5)


def test_z_com_is_in_centimetres() -> None:
    assert Z_COM_UNIT_PER_M == 100.0
    assert step_length(90.0, 0.0, 0.9) == pytest.approx(1.0)


def test_goal_lies_on_the_slope() -> None:
    goal = swing_goal(1.53, 0.13, 0.9, 12.0)
    assert goal.h_m == pytest.approx(goal.g_m * math.tan(math.radians(12.0)))
    assert fixed_step_goal(0.15, 0.0).h_m == 0.0


def test_lower_com_gives_longer_step_for_positive_k() -> None:
    assert step_length(1.53, 0.13, 0.85) > step_length(1.53, 0.13, 0.95)


def test_demo_swing_shape() -> None:
    t, xz = demo_swing_trajectory()
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(xz[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(xz[-1], [0.3, 0.0], atol=1e-12)
    assert 0.05 <= xz[:, 1].max() <= 0.08
    assert np.all(np.diff(xz[:, 0]) >= 0.0)
    assert np.all(xz[:, 1] >= 0.0)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: step_length(float("nan"), 0.1, 0.9), "k"),
        (lambda: step_length(1.0, float("inf"), 0.9), "t"),
        (lambda: step_length(1.0, 0.1, 0.0), "z_com_m"),
        (lambda: swing_goal(1.0, 0.1, 0.9, 25.0), "slope_deg"),
        (lambda: swing_goal(1.0, 0.1, 0.9, -1.0), "slope_deg"),
        (lambda: demo_swing_trajectory(length_m=-0.3), "length_m"),
        (lambda: demo_swing_trajectory(n_samples=2), "n_samples"),
    ],
)
def test_bad_input_names_the_argument(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()
