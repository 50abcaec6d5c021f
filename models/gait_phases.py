"""The four phases of a crutch step (Sect. 2.1.1, Fig. 1): their timing, the swing's DMP and
what the controller plans for a step (``controller.py`` runs them).

Durations in seconds, lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

from exogait.models.dmp import DMP, DMPTrajectory
from exogait.models.gait import SwingGoal, demo_swing_trajectory

CONTROL_PERIOD_STEPS = 5
"""Physics steps per control tick: 5 x 2 ms, a 100 Hz controller as exoskeletons run."""
MAX_FEEDFORWARD_RATE = 2.0
"""Clamp on the fed-forward target rate (rad/s or m/s): a target that jumps is not a motion."""

# Phase durations, seconds. A slow crutch gait: about 3.5 s a step.
SUPPORT_S = 0.2
COM_SHIFT_S = 0.8
"""Duration of the CoM shift onto the stance leg, s. A minimum-jerk move of d over T peaks at
5.8 d / T^2; the crutches' statics absorb about g lambda / h = 9.81 x 0.08 / 0.9 = 0.9 m/s^2,
so moving the CoM d = 0.1 m forward (and up to 0.03 m up on a slope) needs T >= 0.8 s."""
SWING_TRIGGER_WAIT_S = 0.5
"""Longest wait for the lean after the CoM shift; then the swing starts regardless."""
SWING_S = 1.0
TRANSITION_S = 0.8

SWING_CLEARANCE_M = 0.065
"""Peak lift of the demonstration swing the DMP is fitted to."""
SWING_PEAK_FRACTION = 0.45
SWING_ADVANCE = 0.5
"""Fraction of the step (g, h) by which the stance leg carries the pelvis on during the swing."""
LANDING_DEPTH_M = 0.0
"""The DMP goal sits this far below the surface. Zero: with a straight stance leg a goal
below the surface makes the landing leg lift the body off its crutches."""

LEAN_M = 0.08
"""The CoM is moved this far ahead of the stance ankle before the swing. With the crutch
tips about 0.35 m to each side, the single-support triangle (stance foot and both tips)
only contains the CoM when it is several centimetres ahead of the stance ankle."""
LEAN_TOLERANCE_M = 0.01


class Phase(IntEnum):
    """The four phases of a step (Fig. 1)."""

    SUPPORT = 0
    TRANSFER = 1
    SWING = 2
    TRANSITION = 3


@lru_cache(maxsize=1)
def swing_dmp() -> DMP:
    """The DMP of the swing ankle, fitted once to the demonstration swing (x, z)."""
    t, xz = demo_swing_trajectory(clearance_m=SWING_CLEARANCE_M, peak_fraction=SWING_PEAK_FRACTION)
    return DMP.from_demonstration(t, xz)


@dataclass
class StepPlan:
    """What the controller decided for the current step."""

    index: int
    swing: str
    stance: str
    goal: SwingGoal
    z_com_m: float = float("nan")
    swing_path: DMPTrajectory | None = None
    goal_xz: tuple[float, float] = (0.0, 0.0)
    pelvis_start: tuple[float, float] = (0.0, 0.0)
    pelvis_end: tuple[float, float] = (0.0, 0.0)
    front: tuple[float, float] = (0.0, 0.0)
    rear: tuple[float, float] = (0.0, 0.0)
    """The front and rear ankle of the current double-support move (x, z), m."""
    rear_side: str = ""
    heel_rise_rad: float = 0.0
    """How far the rear heel may rise in the current double-support move, rad."""
    lean_m: float = float("nan")
    """How far (m) the CoM was ahead of the stance ankle when the swing started."""
