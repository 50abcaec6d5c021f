"""Tests of the DMP's canonical system, kernels and forcing term (eq. 4-5) and its scaling modes."""

from __future__ import annotations

import numpy as np
import pytest
from test_dmp import DEMO_CLEARANCE_M, MM, rms, sample

from exogait.models.dmp import DEFAULT_ALPHA_S, DMP
from exogait.models.dmp_forcing import (
    MIN_AMPLITUDE_FRACTION,
    SCALING_MODES,
    kernel_centres,
    kernel_features,
    kernel_widths,
    phase,
    tiny_amplitudes,
)
from exogait.models.gait import demo_swing_trajectory


def loop_demo() -> tuple[np.ndarray, np.ndarray]:
    """A demonstration that ends where it starts in every dimension (g == x0)."""
    t = np.linspace(0.0, 1.0, 201)
    y = np.column_stack([0.1 * np.sin(np.pi * t) ** 2, 0.05 * np.sin(2 * np.pi * t) ** 2])
    return t, y + [0.2, -0.1]


DEMO = demo_swing_trajectory(length_m=0.3, clearance_m=DEMO_CLEARANCE_M, duration_s=1.0)


@pytest.fixture(scope="module")
def dmp() -> DMP:
    return DMP.from_demonstration(*DEMO)


def test_phase_is_the_canonical_system_solved_exactly() -> None:
    s = phase([0.0, 0.4, 0.8], duration_s=0.8, alpha_s=3.0)
    np.testing.assert_allclose(s, np.exp(-3.0 * np.array([0.0, 0.5, 1.0])), rtol=1e-15)
    with pytest.raises(ValueError, match=r"^duration_s\b"):
        phase([0.0], duration_s=0.0, alpha_s=3.0)


def test_kernels_neighbours_cross_at_exp_minus_a_quarter() -> None:
    """Module docstring: each kernel falls to exp(-1) at its neighbour's centre, so two
    neighbours cross midway at exp(-1/4)."""
    c = kernel_centres(6, 4.0)
    h = kernel_widths(c)
    np.testing.assert_allclose(np.exp(-h[:-1] * (c[1:] - c[:-1]) ** 2), np.exp(-1.0))
    mid = 0.5 * (c[1:] + c[:-1])
    np.testing.assert_allclose(np.exp(-h[:-1] * (mid - c[:-1]) ** 2), np.exp(-0.25))


def test_features_are_normalised_and_scaled_by_the_phase() -> None:
    """sum_i psi_i(s) s / sum_j psi_j(s) = s: the forcing term of all-ones weights is s."""
    c = kernel_centres(10, 4.0)
    s = np.linspace(np.exp(-4.0), 1.0, 50)
    features = kernel_features(s, c, kernel_widths(c))
    assert features.shape == (50, 10)
    assert np.all(features >= 0.0)
    np.testing.assert_allclose(features.sum(axis=1), s, rtol=1e-12)


def test_tiny_amplitudes_are_relative_to_the_demo_range() -> None:
    y = np.array([[0.0, 0.0, 5.0], [1.0, 2.0, 5.0], [0.0, 2.0 * MIN_AMPLITUDE_FRACTION, 5.0]])
    amplitude = y[-1] - y[0]
    # x: none at all; z: exactly the fraction of its range; a constant dimension: 0 <= 0.
    np.testing.assert_array_equal(tiny_amplitudes(amplitude, y), [True, True, True])
    y[-1, 1] = 3.0 * MIN_AMPLITUDE_FRACTION
    np.testing.assert_array_equal(tiny_amplitudes(y[-1] - y[0], y), [True, False, True])


def test_kernel_centres_are_spaced_in_time() -> None:
    d = DMP(n_dims=1, n_kernels=5, alpha_s=4.0)
    np.testing.assert_allclose(d.centres, np.exp(-4.0 * np.linspace(0.0, 1.0, 5)))
    np.testing.assert_allclose(d.widths[:-1], 1.0 / np.diff(d.centres) ** 2)
    assert np.all(d.widths > 0)


def test_canonical_system_decays_from_one(dmp: DMP) -> None:
    s = dmp.phase([0.0, 0.5, 1.0], duration_s=1.0)
    np.testing.assert_allclose(s, np.exp(-DEFAULT_ALPHA_S * np.array([0.0, 0.5, 1.0])))


def clearance_ratio(d: DMP, x0: list[float], goal: list[float]) -> float:
    traj = d.rollout(x0=x0, goal=goal)
    return float((traj.x[:, 1].max() - x0[1]) / DEMO_CLEARANCE_M)


def test_level_goal_keeps_clearance_by_default(dmp: DMP) -> None:
    assert clearance_ratio(dmp, [0.1, 0.2], [0.5, 0.2]) >= 0.8
    assert clearance_ratio(dmp, [0.0, 0.0], [0.15, 0.0]) >= 0.8


def test_paper_scaling_loses_clearance_on_level_goal() -> None:
    """Eq. (3) multiplies f by g - x0 = 0 in z: no lift. This is why the default exists."""
    t, y = DEMO
    paper = DMP.from_demonstration(t, y, scaling="paper")
    assert abs(clearance_ratio(paper, [0.1, 0.2], [0.5, 0.2])) < 0.01
    # Even the demo itself cannot be reproduced in z.
    assert paper.rollout().x[:, 1].max() < 1.0 * MM


def test_paper_scaling_equals_amplitude_where_demo_amplitude_is_not_zero() -> None:
    t = np.linspace(0.0, 1.0, 101)
    y = (np.sin(0.5 * np.pi * t) ** 2 + 0.2 * np.sin(2 * np.pi * t))[:, None]
    paper = DMP.from_demonstration(t, y, scaling="paper")
    amplitude = DMP.from_demonstration(t, y, scaling="amplitude")
    a = paper.rollout(x0=[0.5], goal=[3.0]).x
    b = amplitude.rollout(x0=[0.5], goal=[3.0]).x
    np.testing.assert_allclose(a, b, atol=1e-9)
    # The paper's weights are the delta_i of eq. (4): f divided by the demo amplitude.
    np.testing.assert_allclose(paper.weights * (y[-1] - y[0]), amplitude.weights, rtol=1e-9)


def test_no_scaling_keeps_forcing_term_unscaled() -> None:
    t, y = DEMO
    none = DMP.from_demonstration(t, y, scaling="none")
    np.testing.assert_allclose(none.forcing_scale([0.0, 0.0], [0.9, 0.3]), [1.0, 1.0])
    traj = none.rollout(goal=[0.4, 0.0])
    assert traj.x[-1, 0] == pytest.approx(0.4, abs=1.0 * MM)
    # Without scaling the x path is not a stretched copy of the demo.
    stretched = sample(traj, t)[:, 0] - y[:, 0] * 0.4 / 0.3
    assert np.max(np.abs(stretched)) > 5.0 * MM


def test_forcing_scale_per_mode() -> None:
    t, y = DEMO
    x0, goal = [0.1, 0.2], [0.7, 0.25]
    scales = {
        mode: DMP.from_demonstration(t, y, scaling=mode).forcing_scale(x0, goal)
        for mode in SCALING_MODES
    }
    np.testing.assert_allclose(scales["amplitude"], [0.6 / 0.3, 1.0])
    np.testing.assert_allclose(scales["paper"], [0.6, 0.05])
    np.testing.assert_allclose(scales["none"], [1.0, 1.0])


@pytest.mark.parametrize("mode", SCALING_MODES)
def test_goal_equal_to_start_gives_no_nan(mode: str) -> None:
    t, y = loop_demo()
    d = DMP.from_demonstration(t, y, scaling=mode)
    assert np.all(np.isfinite(d.weights))
    for traj in (
        d.rollout(),
        d.rollout(x0=[1.0, 1.0], goal=[1.0, 1.0]),
        d.rollout(x0=[1.0, 1.0], goal=[1.3, 1.1]),
    ):
        assert np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.xd))
        assert np.max(np.abs(traj.x)) < 10.0
    if mode != "paper":
        assert rms(sample(d.rollout(), t), y) <= 1.0 * MM
    # A demo with g != x0, rolled out with g == x0.
    swing = DMP.from_demonstration(*DEMO, scaling=mode).rollout(x0=[0.1, 0.0], goal=[0.1, 0.0])
    assert np.all(np.isfinite(swing.x)) and np.all(np.isfinite(swing.xd))
    assert np.max(np.abs(swing.x)) < 10.0
