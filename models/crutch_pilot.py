"""The scripted pilot's crutches in the four-point crutch gait (Sect. 2.1.1 and 3.1): the arm law.

The patient's arms are the gait's second actuator. Each arm is a shoulder hinge and a push
along the crutch (``heha_actuators.py``); the pilot runs this law every control tick from what
a crutch user senses: where the body is against where the gait wants it (trunk, CoM height
and advance), how fast it moves, the crutch tips' places and loads, and whether the legs are
at their limits.

**Push along each planted crutch** (N), the same for every planted arm i:

    F_i = clamp( max((M_g + M_b) / sum_j lambda_j, F_min) + R / n + K_a (l*_i - l_i),
                 F_min, F_max )

- M_g = m g (x*_c - x_p): the moment of the body's weight about the pivot ankle p (the stance
  ankle in swing, the front ankle in double support) with the CoM where the gait plans it
  (x*_c: the measured CoM offset from the pelvis, on the planned pelvis). This is the statics
  of three-point support: the tips carry what the lean of the CoM ahead of the ankle puts on
  them, F ~ W (x_c - x_p) / (x_tip - x_p). Pushing more than that turns the body backward
  about a pinned (passive) ankle; pushing less lets it fall forward onto the tips.
- M_b = m h (omega^2 e + 2 omega v): balance, a critically damped spring on the pelvis's
  forward error e = x_pelvis - x*_pelvis and on the CoM's forward velocity v, with h the CoM's
  height over the pivot and omega = ``BALANCE_OMEGA``: ahead of the plan, push harder. On its
  own this does not make the single-support pendulum stable (omega^2 h = 7-8 m/s^2 < g);
  the arm's stiffness below, which holds the planned shoulder, and in double support the
  exoskeleton's loop on the pelvis (``controller.PELVIS_GAIN``) do. Measured alternatives:
  the statics of the sensed rather than the planned CoM, or omega = 4 rad/s, walk 0-12 deg
  but fall on 18 deg (documented gait, 110/90 N m).
- lambda_j: the moment arm about p of a unit push along crutch j (tip towards shoulder),
  (x_t - x_p) u_z - (z_t - z_p) u_x; uphill the tips are higher, so the same push turns the
  body back more.
- R = sum over knees of max(0, tau_demand - u tau_max) / d(phi): the load the knees cannot
  carry, from each knee's torque demand (its servo's unclipped command) beyond
  u = ``RELIEF_FROM`` of the motor's limit over the knee's lever d(phi) (``pelvis_plan.py``).
  Only in double support with the rear foot flat: there the rear foot reacts the extra
  moment of the push; in single support, or with the rear heel up, nothing would.
- K_a (l*_i - l_i): the arm's stiffness ``ARM_STIFFNESS_N_M`` about the crutch length l*_i the
  planned shoulder needs to reach the planted tip (l_i measured): the arm holds the shoulder
  where the gait plans it, as far as a braced arm does.
- F_min = ``CRUTCH_MIN_PUSH_N`` keeps a planted tip planted; F_max = the patient's strength,
  ``Patient.arm_push_fraction`` (0.6) x the patient's weight (also the actuator's limit).

**Shoulder**: a servo (``heha_actuators.py``, at most ``SHOULDER_TORQUE_NM`` = 60 N m) on the
angle that points the crutch from the planned shoulder at its planted tip with the trunk
upright: the arms hold the trunk's pitch against the planted crutches, the hips hold it
against the legs.

**Placing a crutch**: in the transfer phase the pilot lifts one crutch, swings it forward and
lowers it over ``CRUTCH_MOVE_S``, ``CRUTCH_LEAD_M`` ahead of the swing foot's planned landing.
Only the intent is scripted: where a tip lands and what it carries is the physics' answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exogait.models.heha_actuators import REACH_KP
from exogait.models.heha_geometry import Geometry
from exogait.models.ik import crutch_ik
from exogait.models.sensing import Sensors

CRUTCH_MOVE_S = 0.6
"""How long the pilot takes to lift, swing forward and lower one crutch, s."""
CRUTCH_LEAD_M = 0.35
"""The pilot plants a crutch tip this far ahead of the swing foot's planned landing."""
CRUTCH_LIFT_M = 0.08
CRUTCH_CONTACT_N = 15.0
CRUTCH_PRELOAD_M = 0.001
"""The lowering crutch's reach target ends this far beyond the planned length."""
CRUTCH_MIN_PUSH_N = 40.0
"""The least force a pilot keeps on a planted crutch, N."""
GRAVITY_M_S2 = 9.81
ARM_STIFFNESS_N_M = 5000.0
"""Stiffness of a braced arm along its crutch, N/m: the order of a co-contracted human arm's
endpoint stiffness (a few kN/m); a centimetre of length error changes the push by 50 N, about
5 % of the body weight, so the intended push, not the geometry, sets the crutch load."""
BALANCE_OMEGA = 3.0
"""Natural frequency of the pilot's balance of the forward sway through the arms, rad/s
(0.5 Hz: the band of human standing balance, sway mostly below 1 Hz)."""
MIN_LEVER_M = 0.05
"""The law never divides by a smaller sum of moment arms (a crutch right at the pivot)."""
RELIEF_FROM = 0.8
"""The pilot pushes harder once a knee asks for more than this fraction of its motor's limit."""
MIN_KNEE_LEVER_M = 0.02
"""Smallest knee lever d(phi) used (a straight knee carries its load on the bones)."""


def smooth(s: float) -> float:
    """Minimum-jerk interpolation weight for a phase fraction s in [0, 1] (the crutch's
    motions and the exoskeleton's planned pelvis motions both follow it)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass
class CrutchState:
    """The pilot's plan for one crutch within a step."""

    planted: bool = True
    tip: tuple[float, float] = (0.0, 0.0)
    hold_reach: float = 0.0
    start_shoulder: float = 0.0
    target_tip: tuple[float, float] = (0.0, 0.0)


def planted_crutch_pose(
    geo: Geometry, c: CrutchState, pelvis: tuple[float, float]
) -> tuple[float, float]:
    """Shoulder angle (rad) and shoulder-to-tip length (m) of a planted crutch from the
    planned ``pelvis``'s shoulder, trunk upright."""
    shoulder = (pelvis[0], pelvis[1] + geo.shoulder_z)
    pose = crutch_ik(shoulder, c.tip, 0.0, geo.crutch_splay)
    return pose.shoulder, pose.length


def push_lever(
    tip: tuple[float, float], shoulder: tuple[float, float], pivot: tuple[float, float]
) -> float:
    """lambda: moment (N m per N, backward positive) about ``pivot`` of a push along the
    crutch, the ground's force on the tip pointing from the tip to the shoulder."""
    ux, uz = shoulder[0] - tip[0], shoulder[1] - tip[1]
    norm = math.hypot(ux, uz) or 1.0
    return ((tip[0] - pivot[0]) * uz - (tip[1] - pivot[1]) * ux) / norm


def knee_lever_m(thigh_m: float, shank_m: float, knee_rad: float) -> float:
    """d(phi): the knee's distance from its hip-ankle line, m (``pelvis_plan.py``)."""
    r = math.sqrt(thigh_m**2 + shank_m**2 + 2.0 * thigh_m * shank_m * math.cos(knee_rad))
    return max(thigh_m * shank_m * math.sin(knee_rad) / max(r, 1e-6), MIN_KNEE_LEVER_M)


def knee_relief_n(demand_nm: float, limit_nm: float, lever_m: float) -> float:
    """The load (N) one knee asks the arms to take: its torque demand beyond ``RELIEF_FROM`` of
    its limit, over its lever."""
    return max(abs(demand_nm) - RELIEF_FROM * limit_nm, 0.0) / lever_m


def intended_push_n(
    mass_kg: float,
    com: tuple[float, float],
    pivot: tuple[float, float],
    error_m: float,
    com_rate_m_s: float,
    lever_sum: float,
) -> float:
    """(M_g + M_b) / sum lambda (module docstring): each planted arm's push for the statics of
    the planned CoM ``com`` about ``pivot`` and the balance of the forward error and rate."""
    h = max(com[1] - pivot[1], 0.1)
    moment = mass_kg * (
        GRAVITY_M_S2 * (com[0] - pivot[0])
        + h * (BALANCE_OMEGA**2 * error_m + 2.0 * BALANCE_OMEGA * com_rate_m_s)
    )
    return moment / max(lever_sum, MIN_LEVER_M)


def arm_push_n(intended_n: float, relief_n: float, stretch_m: float, max_push_n: float) -> float:
    """F_i (module docstring) from the intended push, this arm's share of the knees' relief and
    the arm's stretch l*_i - l_i (m)."""
    force = max(intended_n, CRUTCH_MIN_PUSH_N) + relief_n + ARM_STIFFNESS_N_M * stretch_m
    return min(max(force, CRUTCH_MIN_PUSH_N), max_push_n)


def reach_target_for_push(reach_m: float, push_n: float) -> float:
    """Reach target (m) that makes the reach servo push ``push_n`` along the crutch now."""
    return reach_m + push_n / REACH_KP


def moving_crutch_targets(
    geo: Geometry, c: CrutchState, s: Sensors, side: str, t: float
) -> tuple[float, float]:
    """Shoulder (rad) and reach (m) targets that lift, swing forward and lower one crutch
    over ``CRUTCH_MOVE_S``, ``t`` s into the move; the crutch is planted (``c.planted``,
    ``c.tip``) once it is lowering and its tip carries more than ``CRUTCH_CONTACT_N``."""
    rest = geo.crutch_rest_length
    pose = crutch_ik(s.shoulder[side], c.target_tip, s.pitch, geo.crutch_splay)
    lift_end, swing_end = 0.25 * CRUTCH_MOVE_S, 0.7 * CRUTCH_MOVE_S
    if t < lift_end:
        return c.start_shoulder, c.hold_reach - CRUTCH_LIFT_M * smooth(t / lift_end)
    if t < swing_end:
        w = smooth((t - lift_end) / (swing_end - lift_end))
        return (1 - w) * c.start_shoulder + w * pose.shoulder, pose.length - rest - CRUTCH_LIFT_M
    w = smooth((t - swing_end) / (CRUTCH_MOVE_S - swing_end))
    if w > 0.3 and s.crutch_force[side] > CRUTCH_CONTACT_N:
        c.planted = True
        c.tip = s.tip[side]
    reach = pose.length - rest - CRUTCH_LIFT_M + w * (CRUTCH_LIFT_M + CRUTCH_PRELOAD_M)
    return pose.shoulder, reach
