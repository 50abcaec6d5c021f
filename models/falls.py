"""What ends an episode: falls, and steps that are not stable (the brief's "stable step").

A fall is physics, never scripted: the trunk pitches or rolls past a limit, the pelvis sinks
below a height limit, a body other than a foot or a crutch tip touches the ground, or the
simulation diverges. A step is stable when it completes with no fall, the swing foot lands
ahead of the stance foot (a step up the slope, not back down it) and within
``LANDING_TOLERANCE_M`` of its goal, and both feet are down at its end. The episode stops at
the first step that is not stable; m is the number of stable steps before it.
"""

from __future__ import annotations

import math

import mujoco

from exogait.models.heha import HEHA
from exogait.models.sensing import Sensors

MAX_PITCH_DEG = 45.0
MAX_ROLL_DEG = 30.0
MIN_PELVIS_HEIGHT_FRACTION = 0.6
"""Pelvis above the ground beneath it, as a fraction of leg length, below which it is a fall."""
LANDING_TOLERANCE_M = 0.05
MID_SWING = (0.25, 0.75)
"""Mid-swing as fractions of the swing: the toe may drag at toe-off and the heel strikes at the
end, but a foot that touches the ground between these scuffs."""

_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


class GroundContacts:
    """Which robot geoms touch the ground at one instant."""

    def __init__(self, heha: HEHA) -> None:
        self.ground = heha.ground_geom
        self.foot = heha.foot_geoms
        self.allowed = set(heha.foot_geoms.values()) | set(heha.tip_geoms.values())

    def read(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[set[int], str | None]:
        """Geoms in ground contact, and the name of a body that must not touch, if any."""
        touching: set[int] = set()
        ground = self.ground
        for g1, g2 in data.contact.geom[: data.ncon].tolist():
            if g1 == ground:
                touching.add(g2)
            elif g2 == ground:
                touching.add(g1)
        if touching <= self.allowed:
            return touching, None
        for g in touching:
            if g not in self.allowed:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
                return touching, f"ground contact by {name}"
        return touching, None


def fall_criterion(
    heha: HEHA, data: mujoco.MjData, s: Sensors, bad_contact: str | None
) -> str | None:
    """The first fall criterion that fires, or None; ``bad_contact`` is what
    ``GroundContacts.read`` found."""
    # A sum is NaN or infinite whenever one of its terms is: one cheap test for all of qpos
    # and qvel (a Python sum of the lists: NumPy's reductions cost more on arrays this small).
    if not math.isfinite(sum(data.qpos.tolist()) + sum(data.qvel.tolist())):
        return "simulation diverged"
    if data.warning.number[_BADQACC] > 0:
        return "simulation diverged"
    if abs(math.degrees(s.pitch)) > MAX_PITCH_DEG:
        return f"trunk pitch beyond {MAX_PITCH_DEG:g} deg"
    if abs(math.degrees(s.roll)) > MAX_ROLL_DEG:
        return f"trunk roll beyond {MAX_ROLL_DEG:g} deg"
    height = s.pelvis[1] - heha.ground_height(s.pelvis[0])
    if height < MIN_PELVIS_HEIGHT_FRACTION * heha.geometry.leg_length:
        return "pelvis too low"
    return bad_contact


def step_failure(
    foot_x: float, stance_x: float, landing_error_m: float, feet_down: bool
) -> str | None:
    """Why a step that ended with no fall is not stable, or None for a stable step: the swing
    foot at ``foot_x`` (m) landed behind the stance foot at ``stance_x``, or more than
    ``LANDING_TOLERANCE_M`` from its goal, or the feet are not both down."""
    if foot_x <= stance_x:
        return "swing foot landed behind the stance foot: no step up the slope"
    if landing_error_m > LANDING_TOLERANCE_M:
        return f"swing foot landed {100 * landing_error_m:.1f} cm from its goal"
    if not feet_down:
        return "support not re-established"
    return None


def landing_shortfall(foot_x: float, stance_x: float, goal_x: float) -> float:
    """How far (m) the swing foot ended from the nearest acceptable landing.

    Acceptable is within ``LANDING_TOLERANCE_M`` of the goal and ahead of the stance foot; a
    goal behind the stance foot leaves only "just ahead of the stance foot". Zero for a foot
    in that zone. The cost uses it to grade a failed step (``cost.step_costs``).
    """
    low = max(goal_x - LANDING_TOLERANCE_M, stance_x)
    high = max(goal_x + LANDING_TOLERANCE_M, low)
    if low <= foot_x <= high and foot_x > stance_x:
        return 0.0
    return float(min(abs(foot_x - low), abs(foot_x - high)))
