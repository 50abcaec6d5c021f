"""Discrete dynamic movement primitive (DMP) for the swing-ankle path, Sect. 2.1.3, eq. (3)-(6).

The model is the Ijspeert/Schaal discrete DMP the paper uses, one transformation system per
dimension (the swing ankle uses [x, z] in metres), all driven by one canonical system:

* canonical system: tau ds/dt = -alpha_s s, s(0) = 1, solved exactly as
  s(t) = exp(-alpha_s t / tau); tau is the movement duration in seconds, so s has fallen to
  exp(-alpha_s) when the movement ends;
* Gaussian kernels, eq. (5): psi_i(s) = exp(-h_i (s - c_i)^2). The paper calls h_i the
  "height" and c_i the "width"; in fact c_i is the centre and h_i the inverse squared width.
  The centres are spaced evenly in time, c_i = exp(-alpha_s * linspace(0, 1, N)), and
  h_i = 1 / (c_{i+1} - c_i)^2, so each kernel has fallen to exp(-1) at its neighbour's centre
  (neighbours cross at exp(-1/4));
* forcing term, eq. (4): f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s);
* transformation system, eq. (3): tau dv/dt = K (g - x) - D v + scale * f(s), tau dx/dt = v,
  with D = 2 sqrt(K) by default (critically damped). Note that v = tau dx/dt is not the
  velocity; trajectories report the velocity dx/dt in units per second as ``xd``.

Fitting inverts eq. (3) on a demonstration. Eq. (6) as printed,
f = (K (g - x) + D v + tau dv/dt) / (g - x0), has a sign slip; solving eq. (3) for f gives
f = (tau dv/dt - K (g - x) + D v) / (g - x0), which is what is fitted. The weights of all
dimensions come from one batch least-squares regression on the kernel features.

Scaling of the forcing term (the brief's "DMP scaling" decision) is a constructor option:

* ``"amplitude"`` (default): f is multiplied by (g - x0) / (g_demo - x0_demo) per dimension,
  or by 1 where the demonstration's amplitude |g_demo - x0_demo| is tiny (at most
  ``MIN_AMPLITUDE_FRACTION`` of that dimension's range in the demonstration), as dmpbbo does.
  The demo swing starts and ends at height 0, so z keeps its demonstrated clearance whatever
  the goal height, while x stretches with the step length.
* ``"paper"``: f is multiplied by (g - x0), exactly as eq. (3) and (6). Where the demo has
  g == x0 in a dimension the fit divides by 1 instead, to avoid 0/0, but the rollout still
  multiplies by (g - x0): a swing whose goal height equals its start height gets no lift at
  all. That is the paper's behaviour, kept for comparison only.
* ``"none"``: f is used unscaled, as movement_primitives does; the forcing term is the
  demonstration's whatever the new start and goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from exogait.models.checks import finite, finite_array, integer_at_least, positive

ScalingMode = Literal["amplitude", "paper", "none"]
"""How the forcing term is scaled to a new start and goal; see the module docstring."""

SCALING_MODES: tuple[str, ...] = get_args(ScalingMode)

DEFAULT_SCALING: ScalingMode = "amplitude"
"""Keeps the demonstrated clearance when the goal height equals the start height."""

DEFAULT_N_KERNELS: int = 30
"""Kernels per dimension: enough to reproduce the 0.3 m demo swing to well under 1 mm RMS."""

DEFAULT_STIFFNESS: float = 150.0
"""K of eq. (3), in 1/tau^2 units: the spring has natural frequency sqrt(K) / tau rad/s."""

DEFAULT_ALPHA_S: float = 4.0
"""alpha_s of the canonical system: the phase has decayed to exp(-4) = 1.8 % at t = tau."""

MIN_AMPLITUDE_FRACTION: float = 1e-3
"""A demo amplitude |g - x0| at most this fraction of the dimension's range counts as zero."""

MAX_STEPS: int = 1_000_000
"""Upper bound on integration steps per rollout, so a tiny dt fails fast instead of hanging."""


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices only)."""
    norm = float(np.abs(m).sum(axis=1).max())
    # Scale so the norm is <= 0.5: 18 Taylor terms are then exact to machine precision.
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.0 else 0
    a = m / 2.0**squarings
    result = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 19):
        term = term @ a / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def _interpolate(t: np.ndarray, values: np.ndarray, time_s: float) -> np.ndarray:
    """Linear interpolation of ``values`` (n, d) at ``time_s``, clamped to [t[0], t[-1]]."""
    time = min(max(finite("time_s", time_s), float(t[0])), float(t[-1]))
    i = int(np.searchsorted(t, time, side="right")) - 1
    i = min(max(i, 0), len(t) - 2)
    w = (time - t[i]) / (t[i + 1] - t[i])
    return values[i] + w * (values[i + 1] - values[i])


@dataclass(frozen=True)
class DMPTrajectory:
    """A rolled-out DMP: times ``t`` (n,) in s from 0, positions ``x`` (n, d) and velocities
    ``xd`` (n, d) in units/s (m/s for the ankle). The arrays are read-only copies."""

    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray

    def __post_init__(self) -> None:
        t = finite_array("t", self.t, ndim=1).copy()
        x = finite_array("x", self.x, ndim=2).copy()
        xd = finite_array("xd", self.xd, ndim=2).copy()
        if len(t) < 2:
            raise ValueError(f"t must have at least 2 samples, got {len(t)}")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("t must be strictly increasing")
        if x.shape[0] != len(t):
            raise ValueError(f"x must have one row per sample of t, got shape {x.shape}")
        if xd.shape != x.shape:
            raise ValueError(f"xd must have the shape of x {x.shape}, got {xd.shape}")
        for name, arr in (("t", t), ("x", x), ("xd", xd)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def n_dims(self) -> int:
        """Number of dimensions d."""
        return int(self.x.shape[1])

    def at(self, time_s: float) -> np.ndarray:
        """Position (d,) at ``time_s`` by linear interpolation, clamped to the trajectory's span."""
        return _interpolate(self.t, self.x, time_s)

    def velocity_at(self, time_s: float) -> np.ndarray:
        """Velocity (d,) in units/s at ``time_s``, interpolated and clamped like ``at``."""
        return _interpolate(self.t, self.xd, time_s)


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
        self._centres = np.exp(-self._alpha_s * np.linspace(0.0, 1.0, self._n_kernels))
        widths = 1.0 / np.diff(self._centres) ** 2
        self._widths = np.append(widths, widths[-1])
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
        tau = positive("duration_s", duration_s)
        return np.exp(-self._alpha_s * np.asarray(time_s, dtype=float) / tau)

    def _features(self, s: np.ndarray) -> np.ndarray:
        """Normalised kernel features psi_i(s) s / sum_j psi_j(s) of eq. (4)-(5), (n, N)."""
        psi = np.exp(-self._widths * (s[:, None] - self._centres) ** 2)
        # The phase stays inside the span of the centres, so the sum never underflows in use;
        # the floor only protects callers that evaluate f far outside it.
        return psi * s[:, None] / np.maximum(psi.sum(axis=1, keepdims=True), 1e-300)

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
        tiny = np.abs(amplitude) <= MIN_AMPLITUDE_FRACTION * np.ptp(y_arr, axis=0)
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
        """Per-dimension factor multiplying f in eq. (3) for this start and goal, (d,)."""
        self._demo()
        x0_arr = self._vector("x0", x0)
        goal_arr = self._vector("goal", goal)
        if self._scaling == "none":
            return np.ones(self._n_dims)
        if self._scaling == "paper":
            return goal_arr - x0_arr
        safe = np.where(self._demo_tiny, 1.0, self._demo_amplitude)
        return np.where(self._demo_tiny, 1.0, (goal_arr - x0_arr) / safe)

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
        ``dt`` s or slightly less, so that a whole number of steps ends at ``duration_s``.
        The spring-damper part is discretised exactly (matrix exponential) with the forcing
        term linear between samples: accurate and stable for any dt, K and tau.
        """
        demo_x0, demo_goal, demo_duration = self._demo()
        x0_arr = demo_x0 if x0 is None else self._vector("x0", x0)
        goal_arr = demo_goal if goal is None else self._vector("goal", goal)
        tau = demo_duration if duration_s is None else positive("duration_s", duration_s)
        step = positive("dt", dt)
        n_steps = max(1, math.ceil(tau / step - 1e-9))
        if n_steps > MAX_STEPS:
            raise ValueError(f"dt is too small: {n_steps} steps exceed {MAX_STEPS}")
        h = tau / n_steps

        t = np.linspace(0.0, tau, n_steps + 1)
        scale = self.forcing_scale(x0_arr, goal_arr)
        u = scale * (self._features(self.phase(t, tau)) @ self._weights)

        # State [e, v] per dimension with e = x - g: de/dt = v / tau,
        # dv/dt = (-K e - D v + u) / tau. Augmenting with u and its per-step change gives the
        # exact first-order-hold discretisation from one 4x4 exponential.
        m = np.zeros((4, 4))
        m[0, 1] = h / tau
        m[1, 0] = -self._stiffness * h / tau
        m[1, 1] = -self._damping * h / tau
        m[1, 2] = h / tau
        m[2, 3] = 1.0
        ex = _expm(m)
        (p00, p01), (p10, p11) = ex[:2, :2].tolist()
        du = np.diff(u, axis=0)
        q_e = (ex[0, 2] * u[:-1] + ex[0, 3] * du).T.tolist()
        q_v = (ex[1, 2] * u[:-1] + ex[1, 3] * du).T.tolist()

        e_out = np.empty((n_steps + 1, self._n_dims))
        v_out = np.empty((n_steps + 1, self._n_dims))
        # Plain floats: for d = 2 and ~500 steps this beats per-step numpy calls ~10x.
        for j in range(self._n_dims):
            e = float(x0_arr[j] - goal_arr[j])
            v = 0.0
            es = [e]
            vs = [v]
            for qe, qv in zip(q_e[j], q_v[j], strict=True):
                e, v = p00 * e + p01 * v + qe, p10 * e + p11 * v + qv
                es.append(e)
                vs.append(v)
            e_out[:, j] = es
            v_out[:, j] = vs
        return DMPTrajectory(t=t, x=e_out + goal_arr, xd=v_out / tau)
