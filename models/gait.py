"""The swing-ankle goal model of eq. (1)-(2) and the demonstration swing trajectory.

Units. The paper gives no unit for Z_com. Its numbers only make sense with Z_com in
centimetres and g, t in metres: the learned optimum [k, t] = [1.53, 0.13] at Z_com of about
90 cm gives g = 1.53 / 90 + 0.13 = 0.147 m, the step its Fig. 7 discussion compares with the
0.15 m fixed step. ``Z_COM_UNIT_PER_M`` makes that choice explicit.

Geometry. The sagittal plane is x forward (up the slope, horizontally) and z up (against
gravity). g is the step length: the horizontal distance of the swing ankle's goal ahead of
the stance ankle; h = g tan(theta) is the goal's height above the stance ankle, so the foot
lands on the slope surface. Z_com is the height of the whole-body CoM above the stance
ankle, measured at the start of the swing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exogait.models.checks import finite, in_range, integer_at_least, positive

Z_COM_UNIT_PER_M: float = 100.0
"""Z_com enters eq. (1) in centimetres: multiply a height in metres by this."""

MAX_SLOPE_DEG: float = 20.0
"""The steepest slope the product accepts, in degrees."""

DOCUMENTED_GAIT: tuple[float, float] = (1.53, 0.07)
"""[k, t] (t in metres) of the documented good gait, and the default of every episode: the
paper's k, with a t whose 10-step episodes walk on 0 and 12 degrees for the patients tried up
to 90 kg in the default device (docs/simulation.md, "The documented good gait"). The paper's
own optimum [1.53, 0.13] is a step too long for 12 degrees in our HEHA."""


@dataclass(frozen=True)
class SwingGoal:
    """Goal of the swing ankle relative to the stance ankle: step length g and height h, metres."""

    g_m: float
    h_m: float


def step_length(k: float, t: float, z_com_m: float) -> float:
    """Step length g in metres from the CoM height, eq. (1): g = k / Z_com + t (Z_com in cm)."""
    k = finite("k", k)
    t = finite("t", t)
    z = positive("z_com_m", z_com_m)
    return k / (z * Z_COM_UNIT_PER_M) + t


def check_slope(slope_deg: float) -> float:
    """A slope a gait may be planned for, degrees: 0 to ``MAX_SLOPE_DEG`` (the ground a
    perturbed episode walks may differ, ``patient.TERRAIN_SLOPE_RANGE_DEG``)."""
    return in_range("slope_deg", slope_deg, 0.0, MAX_SLOPE_DEG)


def step_height(g_m: float, slope_deg: float) -> float:
    """Step height h in metres on a slope of ``slope_deg`` degrees, eq. (2): h = g tan(theta)."""
    g = finite("g_m", g_m)
    theta = check_slope(slope_deg)
    return g * math.tan(math.radians(theta))


def swing_goal(k: float, t: float, z_com_m: float, slope_deg: float) -> SwingGoal:
    """Goal of the swing ankle, eq. (1)-(2), from [k, t], the CoM height (m) and the slope (deg)."""
    g = step_length(k, t, z_com_m)
    return SwingGoal(g_m=g, h_m=step_height(g, slope_deg))


def fixed_step_goal(g_m: float, slope_deg: float) -> SwingGoal:
    """The paper's fixed-step baseline: a constant step length g (m), h = g tan(theta)."""
    return SwingGoal(g_m=finite("g_m", g_m), h_m=step_height(g_m, slope_deg))


def demo_swing_trajectory(
    length_m: float = 0.3,
    clearance_m: float = 0.065,
    duration_s: float = 1.0,
    n_samples: int = 201,
    peak_fraction: float = 0.45,
) -> tuple[np.ndarray, np.ndarray]:
    """A demonstration swing-ankle path on flat ground: times (s) and positions (n, 2) as [x, z].

    The shape is synthetic but normative, not measured data: the forward motion follows the
    minimum-jerk profile that point-to-point human limb movements follow (Flash & Hogan 1985),
    and the lift is a smooth bump that peaks a little before mid-swing, as ankle height does in
    normal and exoskeleton gait; its default peak of 6.5 cm sits in the 5-8 cm swing clearance
    that crutch-assisted exoskeleton gaits use. The path starts and ends at rest at height 0.
    """
    length = positive("length_m", length_m)
    clearance = positive("clearance_m", clearance_m)
    duration = positive("duration_s", duration_s)
    n = integer_at_least("n_samples", n_samples, 3)
    peak = in_range("peak_fraction", peak_fraction, 0.2, 0.8)
    t = np.linspace(0.0, duration, n)
    s = t / duration
    x = length * (10 * s**3 - 15 * s**4 + 6 * s**5)
    # Warp phase so the bump sin^2(pi u) peaks at s = peak, with zero slope at both ends.
    u = s ** (math.log(0.5) / math.log(peak))
    z = clearance * np.sin(math.pi * u) ** 2
    return t, np.column_stack([x, z])
