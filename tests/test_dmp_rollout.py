"""Tests of the DMP's rollout: eq. (3) integrated exactly, and the trajectory it returns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_dmp import DEMO_CLEARANCE_M, MM, rms, sample

from exogait.models.dmp import DMP
from exogait.models.dmp_rollout import MAX_STEPS, DMPTrajectory, _expm, integrate, time_grid
from exogait.models.gait import demo_swing_trajectory

DEMO = demo_swing_trajectory(length_m=0.3, clearance_m=DEMO_CLEARANCE_M, duration_s=1.0)


@pytest.fixture(scope="module")
def dmp() -> DMP:
    return DMP.from_demonstration(*DEMO)


def test_expm_is_the_matrix_exponential() -> None:
    # A rotation generator: exp is the rotation by the angle, here large enough to need squaring.
    for angle in (0.0, 0.3, 7.0):
        m = np.array([[0.0, -angle], [angle, 0.0]])
        rotation = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
        np.testing.assert_allclose(_expm(m), rotation, atol=1e-12)
    # A nilpotent matrix: the series ends, exp(N) = I + N + N^2 / 2.
    n = np.triu(np.ones((3, 3)), 1)
    np.testing.assert_allclose(_expm(n), np.eye(3) + n + n @ n / 2.0, atol=1e-14)


def test_time_grid_ends_at_the_duration_with_steps_at_most_dt() -> None:
    t = time_grid(1.0, 0.3)
    assert len(t) == 5 and t[0] == 0.0 and t[-1] == 1.0
    assert np.max(np.diff(t)) <= 0.3
    assert len(time_grid(1.0, 0.25)) == 5  # dt divides the duration: no extra step
    assert len(time_grid(0.1, 1.0)) == 2  # at least one step
    with pytest.raises(ValueError, match=rf"^dt is too small: .* exceed {MAX_STEPS}$"):
        time_grid(1.0, 0.5 / MAX_STEPS)


def test_integrate_without_forcing_is_a_critically_damped_spring() -> None:
    """With u = 0 eq. (3) is tau^2 x'' = -K (x - g) - D tau x' from rest: for D = 2 sqrt(K),
    x(t) = g + (x0 - g) (1 + w t) exp(-w t) with w = sqrt(K) / tau, to 1e-9 m."""
    k, tau = 150.0, 0.8
    t = time_grid(tau, 0.01)
    x0, goal = np.array([0.2, -0.1]), np.array([0.5, 0.3])
    traj = integrate(t, np.zeros((len(t), 2)), x0, goal, tau, k, 2.0 * math.sqrt(k))
    w = math.sqrt(k) / tau
    decay = ((1.0 + w * t) * np.exp(-w * t))[:, None]
    np.testing.assert_allclose(traj.x, goal + (x0 - goal) * decay, atol=1e-9)
    rate = (-(w**2) * t * np.exp(-w * t))[:, None]  # d/dt of (1 + w t) exp(-w t)
    np.testing.assert_allclose(traj.xd, (x0 - goal) * rate, atol=1e-9)


def test_velocity_is_the_derivative_of_position(dmp: DMP) -> None:
    traj = dmp.rollout()
    numeric = np.gradient(traj.x, traj.t, axis=0, edge_order=2)
    assert np.max(np.abs(numeric - traj.xd)) < 1e-3  # m/s
    np.testing.assert_allclose(traj.xd[0], 0.0, atol=1e-12)
    assert np.max(np.abs(traj.xd[:, 0])) > 0.4  # a 0.3 m step in 1 s peaks near 0.56 m/s


def test_odd_duration_ends_exactly_and_dt_is_an_upper_bound(dmp: DMP) -> None:
    traj = dmp.rollout(duration_s=0.7317, dt=0.002)
    assert traj.t[-1] == pytest.approx(0.7317, abs=1e-12)
    assert np.max(np.diff(traj.t)) <= 0.002 + 1e-12


def test_coarse_dt_stays_accurate(dmp: DMP) -> None:
    t, y = DEMO
    assert rms(sample(dmp.rollout(dt=0.02), t), y) <= 1.0 * MM


def test_at_interpolates_and_clamps() -> None:
    traj = DMPTrajectory(
        t=np.array([0.0, 1.0, 2.0]),
        x=np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.0]]),
        xd=np.zeros((3, 2)),
    )
    np.testing.assert_allclose(traj.at(0.5), [0.5, 1.0])
    np.testing.assert_allclose(traj.at(1.5), [2.0, 2.0])
    np.testing.assert_allclose(traj.at(2.0), [3.0, 2.0])
    np.testing.assert_allclose(traj.at(-1.0), [0.0, 0.0])
    np.testing.assert_allclose(traj.at(9.0), [3.0, 2.0])
    with pytest.raises(ValueError, match=r"^time_s\b"):
        traj.at(float("nan"))


def test_trajectory_is_read_only(dmp: DMP) -> None:
    traj = dmp.rollout()
    with pytest.raises(ValueError):
        traj.x[0, 0] = 1.0
    with pytest.raises(AttributeError):
        traj.t = np.zeros(3)  # type: ignore[misc]
