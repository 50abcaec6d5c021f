"""Tests of the discrete DMP of eq. (3)-(6), modelled on movement_primitives' DMP tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exogait.models.dmp import (
    DEFAULT_ALPHA_S,
    DEFAULT_N_KERNELS,
    DEFAULT_SCALING,
    DEFAULT_STIFFNESS,
    DMP,
    SCALING_MODES,
    DMPTrajectory,
)
from exogait.models.gait import demo_swing_trajectory

MM = 1e-3
DEMO_CLEARANCE_M = 0.065


@pytest.fixture(scope="module")
def demo() -> tuple[np.ndarray, np.ndarray]:
    return demo_swing_trajectory(length_m=0.3, clearance_m=DEMO_CLEARANCE_M, duration_s=1.0)


@pytest.fixture(scope="module")
def dmp(demo: tuple[np.ndarray, np.ndarray]) -> DMP:
    t, y = demo
    return DMP.from_demonstration(t, y)


def sample(traj: DMPTrajectory, times: np.ndarray) -> np.ndarray:
    return np.array([traj.at(float(ti)) for ti in times])


def rms(a: np.ndarray, b: np.ndarray) -> float:
    """RMS of the Euclidean distance between two (n, d) paths."""
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


# -- defaults and construction --------------------------------------------------------------


def test_defaults() -> None:
    d = DMP(n_dims=2)
    assert d.n_kernels == DEFAULT_N_KERNELS
    assert d.stiffness == DEFAULT_STIFFNESS
    assert d.damping == pytest.approx(2.0 * math.sqrt(DEFAULT_STIFFNESS))
    assert d.alpha_s == DEFAULT_ALPHA_S
    assert d.scaling == DEFAULT_SCALING == "amplitude"
    assert not d.is_fitted
    assert set(SCALING_MODES) == {"amplitude", "paper", "none"}


def test_fit_remembers_demo(dmp: DMP, demo: tuple[np.ndarray, np.ndarray]) -> None:
    t, y = demo
    assert dmp.is_fitted
    np.testing.assert_allclose(dmp.demo_x0, y[0])
    np.testing.assert_allclose(dmp.demo_goal, y[-1])
    assert dmp.demo_duration_s == pytest.approx(t[-1] - t[0])
    assert dmp.weights.shape == (DEFAULT_N_KERNELS, 2)


def test_unfitted_rollout_raises() -> None:
    with pytest.raises(RuntimeError, match="fit"):
        DMP(n_dims=2).rollout()


# -- reproduction and generalisation --------------------------------------------------------


def test_reproduces_demo_swing_within_1mm_rms(
    dmp: DMP, demo: tuple[np.ndarray, np.ndarray]
) -> None:
    t, y = demo
    traj = dmp.rollout()
    assert traj.t[0] == 0.0
    assert traj.t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(traj.x[0], y[0], atol=1e-12)
    assert rms(sample(traj, t), y) <= 1.0 * MM
    assert np.linalg.norm(traj.x[-1] - y[-1]) <= 1.0 * MM
    # The clearance itself is reproduced, not only on average.
    assert traj.x[:, 1].max() == pytest.approx(DEMO_CLEARANCE_M, abs=1.0 * MM)


def test_reproduces_demo_shifted_in_time(demo: tuple[np.ndarray, np.ndarray]) -> None:
    t, y = demo
    traj = DMP.from_demonstration(t + 3.0, y).rollout()
    assert traj.duration_s == pytest.approx(1.0)
    assert rms(sample(traj, t), y) <= 1.0 * MM


def test_new_goal_is_reached_within_1mm(dmp: DMP) -> None:
    goal = np.array([0.4, 0.05])
    traj = dmp.rollout(goal=goal)
    assert np.linalg.norm(traj.x[-1] - goal) <= 1.0 * MM


def test_new_start_and_goal_in_world_frame(dmp: DMP) -> None:
    # As the controller calls it: ankle behind the stance foot, goal up a slope.
    x0 = np.array([1.20, 0.35])
    goal = np.array([1.20 + 0.45, 0.35 + 0.15 * math.tan(math.radians(10.0))])
    traj = dmp.rollout(x0=x0, goal=goal, duration_s=0.8)
    np.testing.assert_allclose(traj.x[0], x0, atol=1e-12)
    assert traj.t[-1] == pytest.approx(0.8)
    assert np.linalg.norm(traj.x[-1] - goal) <= 1.0 * MM
    assert np.linalg.norm(traj.at(0.8) - goal) <= 1.0 * MM


@pytest.mark.parametrize("goal_x", [0.2, 0.25, 0.3, 0.35, 0.4])
def test_moving_goal_moves_end_and_keeps_shape(
    dmp: DMP, demo: tuple[np.ndarray, np.ndarray], goal_x: float
) -> None:
    """Fig. 3: goals along x; each dimension's path stays correlated with the demo's."""
    t, y = demo
    x = sample(dmp.rollout(goal=[goal_x, 0.0]), t)
    assert x[-1, 0] == pytest.approx(goal_x, abs=1.0 * MM)
    for k in range(2):
        assert np.corrcoef(x[:, k], y[:, k])[0, 1] > 0.99
    # Amplitude scaling stretches x exactly by the step ratio.
    np.testing.assert_allclose(x[:, 0], y[:, 0] * goal_x / 0.3, atol=1.0 * MM)


def test_goal_in_z_moves_end_in_z(dmp: DMP) -> None:
    ends = [dmp.rollout(goal=[0.3, h]).x[-1, 1] for h in (0.0, 0.03, 0.06)]
    np.testing.assert_allclose(ends, [0.0, 0.03, 0.06], atol=1.0 * MM)


# -- temporal scaling -------------------------------------------------------------------------


@pytest.mark.parametrize("factor", [2.0, 0.6])
def test_temporal_scaling_keeps_path(dmp: DMP, demo: tuple[np.ndarray, np.ndarray], factor: float):
    t, y = demo
    slow = dmp.rollout(duration_s=factor)
    assert slow.t[-1] == pytest.approx(factor)
    # Same phase, same position: x_slow(factor * t) == demo(t).
    assert np.max(np.linalg.norm(sample(slow, factor * t) - y, axis=1)) <= 1.0 * MM
    # Velocities scale by 1 / factor.
    base = dmp.rollout()
    np.testing.assert_allclose(
        np.max(np.abs(slow.xd), axis=0), np.max(np.abs(base.xd), axis=0) / factor, rtol=1e-2
    )


# -- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"n_dims": 0}, "n_dims"),
        ({"n_dims": 1.5}, "n_dims"),
        ({"n_dims": 2, "n_kernels": 1}, "n_kernels"),
        ({"n_dims": 2, "stiffness": 0.0}, "stiffness"),
        ({"n_dims": 2, "stiffness": -1.0}, "stiffness"),
        ({"n_dims": 2, "stiffness": float("nan")}, "stiffness"),
        ({"n_dims": 2, "damping": 0.0}, "damping"),
        ({"n_dims": 2, "damping": float("inf")}, "damping"),
        ({"n_dims": 2, "alpha_s": 0.0}, "alpha_s"),
        ({"n_dims": 2, "scaling": "linear"}, "scaling"),
    ],
)
def test_bad_constructor_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        DMP(**kwargs)


def test_bad_demonstrations(demo: tuple[np.ndarray, np.ndarray]) -> None:
    t, y = demo
    d = DMP(n_dims=2)
    bad_t = t.copy()
    bad_t[5] = float("nan")
    bad_y = y.copy()
    bad_y[5, 1] = float("inf")
    repeated = t.copy()
    repeated[5] = repeated[4]
    cases = [
        (([], np.zeros((0, 2))), "t"),
        ((t, []), "y"),
        ((t[:-1], y), "y"),
        ((t, y[:-1]), "y"),
        ((t[:2], y[:2]), "t"),
        ((t[::-1], y), "t"),
        ((repeated, y), "t"),
        ((bad_t, y), "t"),
        ((t, bad_y), "y"),
        ((t, y[:, :1]), "y"),
        ((t, np.zeros((len(t), 2, 1))), "y"),
    ]
    for (tt, yy), name in cases:
        with pytest.raises(ValueError, match=rf"^{name}\b"):
            d.fit(tt, yy)
    with pytest.raises(ValueError, match=r"^y\b"):
        DMP.from_demonstration(t, np.zeros((len(t), 2, 1)))
    with pytest.raises(ValueError, match=r"^scaling\b"):
        DMP.from_demonstration(t, y, scaling="exact")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"x0": [0.0]}, "x0"),
        ({"x0": [0.0, 0.0, 0.0]}, "x0"),
        ({"x0": [0.0, float("nan")]}, "x0"),
        ({"goal": [0.3]}, "goal"),
        ({"goal": [[0.3, 0.0]]}, "goal"),
        ({"goal": [0.3, float("inf")]}, "goal"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.002}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"dt": 1e-9}, "dt"),
    ],
)
def test_bad_rollout_arguments(dmp: DMP, kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        dmp.rollout(**kwargs)
