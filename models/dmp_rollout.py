"""Rolling a DMP out: the transformation system, eq. (3), integrated exactly, and its trajectory.

Eq. (3): tau dv/dt = K (g - x) - D v + scale * f(s), tau dx/dt = v. Note that v = tau dx/dt is
not the velocity; trajectories report the velocity dx/dt in units per second as ``xd``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exogait.models.checks import finite, finite_array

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


def time_grid(duration_s: float, dt: float) -> np.ndarray:
    """Sample times from 0 to exactly ``duration_s`` (s), ``dt`` s apart or slightly less, so
    that a whole number of steps ends at ``duration_s``; at most ``MAX_STEPS`` steps."""
    n_steps = max(1, math.ceil(duration_s / dt - 1e-9))
    if n_steps > MAX_STEPS:
        raise ValueError(f"dt is too small: {n_steps} steps exceed {MAX_STEPS}")
    return np.linspace(0.0, duration_s, n_steps + 1)


def integrate(
    t: np.ndarray,
    u: np.ndarray,
    x0: np.ndarray,
    goal: np.ndarray,
    duration_s: float,
    stiffness: float,
    damping: float,
) -> DMPTrajectory:
    """Integrate eq. (3) from rest at ``x0`` (d,) towards ``goal`` (d,) on the grid ``t`` of
    ``time_grid(duration_s, dt)``, tau = ``duration_s``, with the scaled forcing term
    ``u`` = scale * f(s(t)) (n, d) sampled at ``t``; K = ``stiffness``, D = ``damping``.

    The spring-damper part is discretised exactly (matrix exponential) with the forcing term
    linear between samples: accurate and stable for any dt, K and tau.
    """
    tau = duration_s
    n_steps = len(t) - 1
    n_dims = u.shape[1]
    h = tau / n_steps
    # State [e, v] per dimension with e = x - g: de/dt = v / tau,
    # dv/dt = (-K e - D v + u) / tau. Augmenting with u and its per-step change gives the
    # exact first-order-hold discretisation from one 4x4 exponential.
    m = np.zeros((4, 4))
    m[0, 1] = h / tau
    m[1, 0] = -stiffness * h / tau
    m[1, 1] = -damping * h / tau
    m[1, 2] = h / tau
    m[2, 3] = 1.0
    ex = _expm(m)
    (p00, p01), (p10, p11) = ex[:2, :2].tolist()
    du = np.diff(u, axis=0)
    q_e = (ex[0, 2] * u[:-1] + ex[0, 3] * du).T.tolist()
    q_v = (ex[1, 2] * u[:-1] + ex[1, 3] * du).T.tolist()

    e_out = np.empty((n_steps + 1, n_dims))
    v_out = np.empty((n_steps + 1, n_dims))
    # Plain floats: for d = 2 and ~500 steps this beats per-step numpy calls ~10x.
    for j in range(n_dims):
        e = float(x0[j] - goal[j])
        v = 0.0
        es = [e]
        vs = [v]
        for qe, qv in zip(q_e[j], q_v[j], strict=True):
            e, v = p00 * e + p01 * v + qe, p10 * e + p11 * v + qv
            es.append(e)
            vs.append(v)
        e_out[:, j] = es
        v_out[:, j] = vs
    return DMPTrajectory(t=t, x=e_out + goal, xd=v_out / tau)
