"""The DMP's canonical system, Gaussian kernels and forcing term, eq. (4)-(5), and its scaling.

* canonical system: tau ds/dt = -alpha_s s, s(0) = 1, solved exactly as
  s(t) = exp(-alpha_s t / tau); tau is the movement duration in seconds, so s has fallen to
  exp(-alpha_s) when the movement ends;
* Gaussian kernels, eq. (5): psi_i(s) = exp(-h_i (s - c_i)^2). The paper calls h_i the
  "height" and c_i the "width"; in fact c_i is the centre and h_i the inverse squared width.
  The centres are spaced evenly in time, c_i = exp(-alpha_s * linspace(0, 1, N)), and
  h_i = 1 / (c_{i+1} - c_i)^2, so each kernel has fallen to exp(-1) at its neighbour's centre
  (neighbours cross at exp(-1/4));
* forcing term, eq. (4): f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s).

Scaling of the forcing term to a new start and goal (the brief's "DMP scaling" decision) is a
constructor option of ``dmp.DMP``:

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

from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from exogait.models.checks import positive

ScalingMode = Literal["amplitude", "paper", "none"]
"""How the forcing term is scaled to a new start and goal; see the module docstring."""

SCALING_MODES: tuple[str, ...] = get_args(ScalingMode)

DEFAULT_SCALING: ScalingMode = "amplitude"
"""Keeps the demonstrated clearance when the goal height equals the start height."""

MIN_AMPLITUDE_FRACTION: float = 1e-3
"""A demo amplitude |g - x0| at most this fraction of the dimension's range counts as zero."""


def phase(time_s: ArrayLike, duration_s: float, alpha_s: float) -> np.ndarray:
    """Canonical system tau ds/dt = -alpha_s s with tau = ``duration_s`` (s), solved exactly."""
    tau = positive("duration_s", duration_s)
    return np.exp(-alpha_s * np.asarray(time_s, dtype=float) / tau)


def kernel_centres(n_kernels: int, alpha_s: float) -> np.ndarray:
    """Centres c_i of eq. (5), in phase units, spaced evenly in time, (N,)."""
    return np.exp(-alpha_s * np.linspace(0.0, 1.0, n_kernels))


def kernel_widths(centres: np.ndarray) -> np.ndarray:
    """Inverse squared widths h_i of eq. (5), 1 / (c_{i+1} - c_i)^2; the last repeats, (N,)."""
    widths = 1.0 / np.diff(centres) ** 2
    return np.append(widths, widths[-1])


def kernel_features(s: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Normalised kernel features psi_i(s) s / sum_j psi_j(s) of eq. (4)-(5) at phases ``s``
    (n,): (n, N). The forcing term is these features times the weights (N, d)."""
    psi = np.exp(-widths * (s[:, None] - centres) ** 2)
    # The phase stays inside the span of the centres, so the sum never underflows in use;
    # the floor only protects callers that evaluate f far outside it.
    return psi * s[:, None] / np.maximum(psi.sum(axis=1, keepdims=True), 1e-300)


def tiny_amplitudes(amplitude: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Dimensions whose demo amplitude g - x0 (d,) counts as zero against the range of the
    demonstration ``y`` (n, d) (``MIN_AMPLITUDE_FRACTION``), (d,) bool."""
    return np.abs(amplitude) <= MIN_AMPLITUDE_FRACTION * np.ptp(y, axis=0)


def forcing_scale(
    scaling: ScalingMode,
    x0: np.ndarray,
    goal: np.ndarray,
    demo_amplitude: np.ndarray,
    demo_tiny: np.ndarray,
) -> np.ndarray:
    """Per-dimension factor multiplying f in eq. (3) for this start and goal, (d,); the demo's
    amplitude g - x0 and which of its dimensions are tiny come from the fit."""
    if scaling == "none":
        return np.ones(len(x0))
    if scaling == "paper":
        return goal - x0
    safe = np.where(demo_tiny, 1.0, demo_amplitude)
    return np.where(demo_tiny, 1.0, (goal - x0) / safe)
