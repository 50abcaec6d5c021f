"""Where the exoskeleton puts the pelvis: a near-straight stance leg, toe-off behind (sagittal).

Why straight. A knee's torque is the load through the leg times the knee's distance from the
line the load acts along; for a load along the hip-ankle line that distance is

    d(phi) = l_t l_s sin(phi) / r,    r = sqrt(l_t^2 + l_s^2 + 2 l_t l_s cos(phi)),

with thigh and shank l_t, l_s (0.43 m each for the 1.75 m patient) and knee flexion phi:
0.12 m at the 31 deg crouch this model walked in before, 0.037 m at 10 deg. A 90 N m knee
holds at most about 740 N (three quarters of the HEHA's weight) at 31 deg, 2400 N at 10 deg.

The plan, with L the leg length (hip to ankle, knee straight):

- **single support** (swing): the pelvis rides the circle of radius R_s = ``STANCE_REACH`` L
  about the stance ankle a: z = z_a + sqrt(R_s^2 - (x - x_a)^2) (the stiff-legged vault of
  an inverted pendulum);
- **double support** (transfer, transition): at every tick of a planned path, not only at its
  ends, the pelvis stays within ``MAX_LEG_EXTENSION`` L of the front ankle and within R_s of
  the rear ankle, flat or, once the CoM is past the front ankle, lifted on its toe:

      z <= max over rise in [0, rise_allowed] of  z_r(rise) + sqrt(R_s^2 - (x - x_r(rise))^2),

  where (x_r, z_r)(rise) is the rear ankle after the heel rose by ``rise`` about the toe
  (``lifted_ankle``). A foot on its toe carries almost nothing through a passive ankle (the
  foot is a two-force link between toe and ankle; only the ankle spring's ~20 N m over the
  0.2 m toe lever, about 100 N, presses the toe down), so the rear heel may rise only where
  the rear foot is not needed: once the CoM is past the front ankle, in the CoM shift onto
  the stance leg before its swing.

What geometry forbids. On a slope theta the front ankle of a step g is h = g tan(theta)
higher. Both legs straight at once would put the pelvis on the perpendicular bisector of the
two ankles, tilted back by theta: 0.22 m behind the rear foot for g = 0.088 m on 18 deg,
where no crutch gait balances. With the rear foot flat the pelvis over the front ankle is at
most sqrt(R_s^2 - g^2) above the rear ankle, so the front leg is r_f = sqrt(R_s^2 - g^2) - h
long: knee 14 / 22 / 28 / 33 deg on 0 / 6 / 12 / 18 deg for g = 0.088 m, where a 90 N m knee
holds 1740 / 1110 / 880 / 740 N (the 1.75 m patient's HEHA weighs 963 N), and 21 / 30 / 38 /
44 deg for g = 0.148 m (1140 / 800 / 650 / 560 N). That flexed front knee in double support
carries the knee torque that single support no longer does; on 18 deg with the long step the
arms or the rear foot must carry at least 40 % of the weight while the front knee is that bent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STANCE_REACH = 0.998
"""Hip-to-ankle distance of a supporting leg, fraction of the leg length: knee flexed
2 acos(0.998) = 7.2 deg, which the servo's sag under load (1500 N m/rad: about 1 deg at
30 N m) brings to 8-9 deg, under the 10 deg target. Straighter is a singularity: near full
extension the leg's length hardly changes with the knee angle, so the knee loses its hold
on the pelvis height."""
MAX_LEG_EXTENSION = 0.999
"""The inverse kinematics never asks for more than this of the leg length (knee 5 deg)."""
HEEL_RISE_MAX_RAD = math.radians(25.0)
"""Largest heel rise of the rear foot about its toe: in walking the foot is about 20-30 deg
plantarflexed to the ground at toe-off."""
HEEL_RISE_RATE_RAD_S = 1.0
"""How fast the rear heel may rise, rad/s: 25 deg in about 0.4 s, the duration of push-off in
walking (a heel let free at once makes the pelvis target jump)."""
_HEEL_RISE_SAMPLES = 6


@dataclass(frozen=True)
class LegReach:
    """The lengths the plan needs, metres, and the slope, radians."""

    leg_m: float
    toe_m: float
    """Ankle to toe along the sole."""
    ankle_height_m: float
    slope_rad: float


def circle_height(x: float, ankle: tuple[float, float], radius: float) -> float:
    """Height of a pelvis at ``x`` that is ``radius`` from ``ankle`` (-inf out of reach)."""
    dx = x - ankle[0]
    if abs(dx) >= radius:
        return -math.inf
    return ankle[1] + math.sqrt(radius * radius - dx * dx)


def lifted_ankle(ankle: tuple[float, float], reach: LegReach, rise: float) -> tuple[float, float]:
    """The ankle of a foot flat on the slope after its heel rose by ``rise`` rad about the toe."""

    def foot(a: float) -> tuple[float, float]:  # ankle-to-toe vector, foot pitched by a
        return (
            reach.toe_m * math.cos(a) + reach.ankle_height_m * math.sin(a),
            reach.toe_m * math.sin(a) - reach.ankle_height_m * math.cos(a),
        )

    flat, pitched = foot(reach.slope_rad), foot(reach.slope_rad - rise)
    return ankle[0] + flat[0] - pitched[0], ankle[1] + flat[1] - pitched[1]


def _rises(max_rise: float) -> list[float]:
    if max_rise <= 0.0:
        return [0.0]
    return [max_rise * i / (_HEEL_RISE_SAMPLES - 1) for i in range(_HEEL_RISE_SAMPLES)]


def double_support_height(
    reach: LegReach,
    x: float,
    front: tuple[float, float],
    rear: tuple[float, float],
    z: float,
    rise_allowed: float,
) -> float:
    """``z`` capped to what both legs reach at ``x`` (module docstring)."""
    z = min(z, circle_height(x, front, MAX_LEG_EXTENSION * reach.leg_m))
    radius = STANCE_REACH * reach.leg_m
    rear_z = max(
        circle_height(x, lifted_ankle(rear, reach, rise), radius) for rise in _rises(rise_allowed)
    )
    return min(z, rear_z)


def double_support_target(
    reach: LegReach,
    x: float,
    front: tuple[float, float],
    rear: tuple[float, float],
    rise_allowed: float,
) -> float:
    """Pelvis height at ``x`` in double support: the front leg as straight as in single
    support unless the rear leg cannot reach that high."""
    z = circle_height(x, front, STANCE_REACH * reach.leg_m)
    return double_support_height(reach, x, front, rear, z, rise_allowed)


def rear_ankle_target(
    reach: LegReach, pelvis: tuple[float, float], ankle: tuple[float, float], rise_allowed: float
) -> tuple[float, float]:
    """Where the rear leg puts its ankle under ``pelvis``: the planted ankle, or the least heel
    rise (up to ``rise_allowed``) that brings the ankle within reach of the pelvis. The leg
    aims at the planted foot, never at where it is measured, so it does not drag the foot."""
    radius = STANCE_REACH * reach.leg_m
    target = ankle
    for rise in _rises(rise_allowed):
        target = lifted_ankle(ankle, reach, rise)
        if math.hypot(pelvis[0] - target[0], pelvis[1] - target[1]) <= radius:
            break
    return target
