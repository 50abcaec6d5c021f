"""Discrete dynamic movement primitive (DMP) for the swing-ankle path, Sect. 2.1.3, eq. (3)-(6).

The model is the Ijspeert/Schaal discrete DMP the paper uses, one transformation system per
dimension (the swing ankle uses [x, z] in metres), all driven by one canonical system:

* the canonical system, the Gaussian kernels of eq. (5), the forcing term of eq. (4) and its
  scaling to a new start and goal: ``dmp_forcing.py``;
* transformation system, eq. (3): tau dv/dt = K (g - x) - D v + scale * f(s), tau dx/dt = v,
  with D = 2 sqrt(K) by default (critically damped), integrated in ``dmp_rollout.py``.

Fitting inverts eq. (3) on a demonstration. Eq. (6) as printed,
f = (K (g - x) + D v + tau dv/dt) / (g - x0), has a sign slip; solving eq. (3) for f gives
f = (tau dv/dt - K (g - x) + D v) / (g - x0), which is what is fitted. The weights of all
dimensions come from one batch least-squares regression on the kernel features.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from exogait.models.checks import finite_array, integer_at_least, positive
from exogait.models.dmp_forcing import (
    DEFAULT_SCALING,
    SCALING_MODES,
    ScalingMode,
    forcing_scale,
    kernel_centres,
    kernel_features,
    kernel_widths,
    phase,
    tiny_amplitudes,
)
from exogait.models.dmp_rollout import DMPTrajectory, integrate, time_grid

DEFAULT_N_KERNELS: int = 30
"""Kernels per dimension: enough to reproduce the 0.3 m demo swing to well under 1 mm RMS."""

DEFAULT_STIFFNESS: float = 150.0
"""K of eq. (3), in 1/tau^2 units: the spring has natural frequency sqrt(K) / tau rad/s."""

DEFAULT_ALPHA_S: float = 4.0
"""alpha_s of the canonical system: the phase has decayed to exp(-4) = 1.8 % at t = tau."""


class DMP:
    """A discrete multi-dimensional DMP, eq. (3)-(6); see the module docstring for the model.

    Construct it unfitted and call ``fit``, or use ``from_demonstration``. ``rollout`` then
    generates a trajectory to a new start, goal and duration; its defaults are the demo's.

    Args:
        n_dims: number of dimensions d (2 for the swing ankle's [x, z]).
        n_kernels: Gaussian kernels N per dimension, eq. (5); at least 2.
        stiffness: K of eq. (3), > 0.
        damping: D of eq. (3), > 0; None gives 2 sqrt(K), critical damping.
        alpha_s: decay rate of the canonical system, > 0.
        scaling: forcing-term scaling, "amplitude" (default), "paper" or "none".
    """

    def __init__(
        self,
        n_dims: int,
        n_kernels: int = DEFAULT_N_KERNELS,
        stiffness: float = DEFAULT_STIFFNESS,
        damping: float | None = None,
        alpha_s: float = DEFAULT_ALPHA_S,
        scaling: ScalingMode = DEFAULT_SCALING,
    ) -> None:
        self._n_dims = integer_at_least("n_dims", n_dims, 1)
        self._n_kernels = integer_at_least("n_kernels", n_kernels, 2)
        self._stiffness = positive("stiffness", stiffness)
        self._damping = (
            2.0 * math.sqrt(self._stiffness) if damping is None else positive("damping", damping)
        )
        self._alpha_s = positive("alpha_s", alpha_s)
        if scaling not in SCALING_MODES:
            raise ValueError(f"scaling must be one of {SCALING_MODES}, got {scaling!r}")
        self._scaling: ScalingMode = scaling
        self._centres = kernel_centres(self._n_kernels, self._alpha_s)
        self._widths = kernel_widths(self._centres)
        self._weights = np.zeros((self._n_kernels, self._n_dims))
        self._demo_x0: np.ndarray | None = None
        self._demo_goal: np.ndarray | None = None
        self._demo_duration_s: float | None = None
        self._demo_amplitude = np.zeros(self._n_dims)
        self._demo_tiny = np.ones(self._n_dims, dtype=bool)

    @classmethod
    def from_demonstration(
        cls,
        t: ArrayLike,
        y: ArrayLike,
        *,
        n_kernels: int = DEFAULT_N_KERNELS,
        stiffness: float = DEFAULT_STIFFNESS,
        damping: float | None = None,
        alpha_s: float = DEFAULT_ALPHA_S,
        scaling: ScalingMode = DEFAULT_SCALING,
    ) -> DMP:
        """A DMP fitted to the demonstration ``t`` (n,) in s, ``y`` (n, d); see ``fit``."""
        y_arr = finite_array("y", y)
        if y_arr.ndim not in (1, 2):
            raise ValueError(f"y must have shape (n,) or (n, d), got {y_arr.shape}")
        dmp = cls(
            n_dims=1 if y_arr.ndim == 1 else y_arr.shape[1],
            n_kernels=n_kernels,
            stiffness=stiffness,
            damping=damping,
            alpha_s=alpha_s,
            scaling=scaling,
        )
        dmp.fit(t, y_arr)
        return dmp

    # -- read-only parameters ------------------------------------------------------------

    @property
    def n_dims(self) -> int:
        """Number of dimensions d."""
        return self._n_dims

    @property
    def n_kernels(self) -> int:
        """Gaussian kernels N per dimension."""
        return self._n_kernels

    @property
    def stiffness(self) -> float:
        """K of eq. (3)."""
        return self._stiffness

    @property
    def damping(self) -> float:
        """D of eq. (3)."""
        return self._damping

    @property
    def alpha_s(self) -> float:
        """Decay rate of the canonical system."""
        return self._alpha_s

    @property
    def scaling(self) -> ScalingMode:
        """Forcing-term scaling mode."""
        return self._scaling

    @property
    def centres(self) -> np.ndarray:
        """Kernel centres c_i of eq. (5), in phase units, (N,)."""
        return self._centres.copy()

    @property
    def widths(self) -> np.ndarray:
        """Kernel inverse squared widths h_i of eq. (5), (N,)."""
        return self._widths.copy()

    @property
    def weights(self) -> np.ndarray:
        """Kernel weights w_i (delta_i in the paper) of eq. (4), (N, d)."""
        return self._weights.copy()

    @property
    def is_fitted(self) -> bool:
        """Whether ``fit`` has been called."""
        return self._demo_duration_s is not None

    @property
    def demo_x0(self) -> np.ndarray:
        """Start of the demonstration (d,)."""
        return self._demo()[0].copy()

    @property
    def demo_goal(self) -> np.ndarray:
        """End (goal) of the demonstration (d,)."""
        return self._demo()[1].copy()

    @property
    def demo_duration_s(self) -> float:
        """Duration of the demonstration, s."""
        return self._demo()[2]

    # -- model ---------------------------------------------------------------------------

    def phase(self, time_s: ArrayLike, duration_s: float) -> np.ndarray:
        """Canonical system tau ds/dt = -alpha_s s with tau = ``duration_s``, solved exactly."""
        return phase(time_s, duration_s, self._alpha_s)

    def _features(self, s: np.ndarray) -> np.ndarray:
        """Normalised kernel features of eq. (4)-(5) at phases ``s`` (n,), (n, N)."""
        return kernel_features(s, self._centres, self._widths)

    def forcing(self, s: ArrayLike) -> np.ndarray:
        """Forcing term f(s) of eq. (4), before scaling, at phases ``s`` (n,): (n, d)."""
        s_arr = np.atleast_1d(finite_array("s", s))
        if s_arr.ndim != 1:
            raise ValueError(f"s must be a scalar or 1-D, got shape {s_arr.shape}")
        return self._features(s_arr) @ self._weights

    def _demo(self) -> tuple[np.ndarray, np.ndarray, float]:
        if self._demo_x0 is None or self._demo_goal is None or self._demo_duration_s is None:
            raise RuntimeError("the DMP has not been fitted: call fit() or from_demonstration()")
        return self._demo_x0, self._demo_goal, self._demo_duration_s

    def fit(self, t: ArrayLike, y: ArrayLike) -> None:
        """Fit the weights to a demonstration: times ``t`` (n,) in s, positions ``y`` (n, d).

        The target of eq. (6) (sign corrected, see the module docstring) is computed with
        tau = the demo's duration and finite-difference derivatives, divided by the scaling
        of the chosen mode, and regressed onto the kernel features by batch least squares.
        The demo starts at rest: rollouts start with zero velocity.
        """
        t_arr = finite_array("t", t, ndim=1)
        y_arr = finite_array("y", y)
        if y_arr.ndim == 1:
            y_arr = y_arr[:, None]
        if y_arr.ndim != 2:
            raise ValueError(f"y must have shape (n,) or (n, d), got {y_arr.shape}")
        if len(t_arr) < 3:
            raise ValueError(f"t must have at least 3 samples, got {len(t_arr)}")
        if y_arr.shape[0] != len(t_arr):
            raise ValueError(
                f"y must have one row per sample of t ({len(t_arr)}), got {y_arr.shape[0]}"
            )
        if y_arr.shape[1] != self._n_dims:
            raise ValueError(f"y must have {self._n_dims} column(s), got {y_arr.shape[1]}")
        if np.any(np.diff(t_arr) <= 0.0):
            raise ValueError("t must be strictly increasing")

        tau = float(t_arr[-1] - t_arr[0])
        x0, goal = y_arr[0].copy(), y_arr[-1].copy()
        amplitude = goal - x0
        tiny = tiny_amplitudes(amplitude, y_arr)
        # Second-order differences at the edges too, so the end points are not biased.
        xd = np.gradient(y_arr, t_arr, axis=0, edge_order=2)
        xdd = np.gradient(xd, t_arr, axis=0, edge_order=2)
        k, d = self._stiffness, self._damping
        target = tau**2 * xdd - k * (goal - y_arr) + d * tau * xd
        if self._scaling == "paper":
            target = target / np.where(tiny, 1.0, amplitude)
        s = self.phase(t_arr - t_arr[0], tau)
        weights, *_ = np.linalg.lstsq(self._features(s), target, rcond=None)

        self._weights = weights
        self._demo_x0, self._demo_goal, self._demo_duration_s = x0, goal, tau
        self._demo_amplitude = amplitude
        self._demo_tiny = tiny

    def forcing_scale(self, x0: ArrayLike, goal: ArrayLike) -> np.ndarray:
        """The factor on f in eq. (3) per dimension for this start and goal, (d,), by the
        scaling mode (``dmp_forcing.forcing_scale``)."""
        self._demo()
        x0_arr = self._vector("x0", x0)
        goal_arr = self._vector("goal", goal)
        return forcing_scale(self._scaling, x0_arr, goal_arr, self._demo_amplitude, self._demo_tiny)

    def _vector(self, name: str, value: ArrayLike) -> np.ndarray:
        arr = np.atleast_1d(finite_array(name, value))
        if arr.shape != (self._n_dims,):
            raise ValueError(f"{name} must have shape ({self._n_dims},), got {arr.shape}")
        return arr

    def rollout(
        self,
        x0: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        duration_s: float | None = None,
        dt: float = 0.002,
    ) -> DMPTrajectory:
        """Integrate eq. (3) from rest at ``x0`` towards ``goal`` over exactly ``duration_s``.

        Defaults are the demonstration's start, goal and duration. tau = ``duration_s``, so
        the path keeps its shape in phase and only its timing stretches. The time step is
        ``dt`` s or slightly less, so that a whole number of steps ends at ``duration_s``;
        ``dmp_rollout.integrate`` says how eq. (3) is discretised.
        """
        demo_x0, demo_goal, demo_duration = self._demo()
        x0_arr = demo_x0 if x0 is None else self._vector("x0", x0)
        goal_arr = demo_goal if goal is None else self._vector("goal", goal)
        tau = demo_duration if duration_s is None else positive("duration_s", duration_s)
        t = time_grid(tau, positive("dt", dt))
        scale = self.forcing_scale(x0_arr, goal_arr)
        u = scale * (self._features(self.phase(t, tau)) @ self._weights)
        return integrate(t, u, x0_arr, goal_arr, tau, self._stiffness, self._damping)
