"""The scripted pilot's crutches in the four-point crutch gait (Sect. 2.1.1 and 3.1).

The pilot holds a planted crutch as the HEHA's "front leg" (Sect. 3.1): shoulder and reach
track the pose that joins the planned shoulder to the planted tip, so the crutch follows the
planned body motion and carries what the body puts on it; the arm never pushes less than
``CRUTCH_MIN_PUSH_N``, so a planted tip stays planted, and never more than the patient's
strength (the reach actuator's force limit). In the transfer phase the pilot lifts one crutch,
swings it forward and lowers it over ``CRUTCH_MOVE_S``, ``CRUTCH_LEAD_M`` ahead of the swing
foot's planned landing. Only the intent is scripted: where a tip lands and what it carries is
the physics' answer.
"""

from __future__ import annotations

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
"""A planted arm's target exceeds the planned length by this: 1 mm at 30 kN/m, 30 N."""
CRUTCH_MIN_PUSH_N = 40.0
"""The least force a pilot keeps on a planted crutch, N."""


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


def planted_crutch_targets(
    geo: Geometry, c: CrutchState, reach_m: float, pelvis: tuple[float, float]
) -> tuple[float, float, bool]:
    """A planted crutch, held as a "front leg" towards the planned ``pelvis`` (x, z), m.

    Returns the shoulder target (rad), the reach target (m) and whether that reach target
    follows the plan alone (False where the minimum push from the measured ``reach_m`` sets
    it: a target made of a measurement gets no velocity feedforward).
    """
    shoulder = (pelvis[0], pelvis[1] + geo.shoulder_z)
    pose = crutch_ik(shoulder, c.tip, 0.0, geo.crutch_splay)
    planned = pose.length - geo.crutch_rest_length + CRUTCH_PRELOAD_M
    least = reach_m + CRUTCH_MIN_PUSH_N / REACH_KP
    return pose.shoulder, max(planned, least), planned >= least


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
