"""The patient, the exoskeleton and the terrain: the inputs of a per-patient HEHA model.

Segment lengths and masses come from Winter's anthropometric table (D. A. Winter,
*Biomechanics and Motor Control of Human Movement*, 4th ed., 2009, Table 4.1 and Fig. 4.1):
lengths as fractions of body height H, masses as fractions of body mass M.
"""

from __future__ import annotations

from dataclasses import dataclass

from exogait.models.checks import in_range
from exogait.models.gait import MAX_SLOPE_DEG
from exogait.models.limits import MAX_SLOPE_ERROR_DEG

# Winter (2009): segment lengths / H.
THIGH_LENGTH_PER_H = 0.245  # hip (greater trochanter) to knee: 0.530 - 0.285
SHANK_LENGTH_PER_H = 0.246  # knee to ankle: 0.285 - 0.039
ANKLE_HEIGHT_PER_H = 0.039
HIP_HEIGHT_PER_H = 0.530
SHOULDER_HEIGHT_PER_H = 0.818
SHOULDER_WIDTH_PER_H = 0.259
FOOT_LENGTH_PER_H = 0.152
HIP_JOINT_SPACING_PER_H = 0.103  # between the hip joint centres, about half the hip width 0.191 H
# Winter (2009): segment masses / M, and centre of mass from the proximal end / segment length.
TRUNK_HEAD_NECK_MASS_FRACTION = 0.578  # head, arms and trunk (HAT) 0.678 without the arms
ARM_MASS_FRACTION = 0.050  # upper arm 0.028 + forearm 0.016 + hand 0.006, one side
THIGH_MASS_FRACTION = 0.100
SHANK_MASS_FRACTION = 0.0465
FOOT_MASS_FRACTION = 0.0145
THIGH_COM_PROXIMAL = 0.433
SHANK_COM_PROXIMAL = 0.433
# Of the hip-to-shoulder distance (greater trochanter to glenohumeral joint), measured up from
# the hip, as Winter's proximal column is: the head lifts it above the trunk's own 0.50, and
# adding the hanging arms brings it to HAT's 0.626.
TRUNK_HEAD_NECK_COM_FROM_HIP = 0.66

MASS_RANGE_KG = (35.0, 150.0)
HEIGHT_RANGE_M = (1.40, 2.10)
TORQUE_LIMIT_RANGE_NM = (10.0, 1000.0)
"""The hip and knee motors' peak torque a device may be given, N m."""
FRICTION_RANGE = (0.1, 2.0)
"""A terrain's sliding friction coefficient (between the ground and the feet or crutch tips)."""
TERRAIN_SLOPE_RANGE_DEG = (-MAX_SLOPE_ERROR_DEG, MAX_SLOPE_DEG + MAX_SLOPE_ERROR_DEG)
"""The slopes a terrain may have, degrees. A gait is planned for 0 to ``MAX_SLOPE_DEG``
(``gait.check_slope``); the ground a perturbed episode walks (``models/perturbation.py``) may
be off by up to ``MAX_SLOPE_ERROR_DEG`` either way: slightly downhill under a flat plan."""


@dataclass(frozen=True)
class Patient:
    """A patient's body: mass (kg), height (m), optional measured leg segments (m), arm strength.

    ``arm_push_fraction`` is the largest force one arm can push down a crutch with, as a fraction
    of the patient's body weight; it caps the crutch actuators.
    """

    mass_kg: float = 75.0
    height_m: float = 1.75
    thigh_length_m: float | None = None
    shank_length_m: float | None = None
    arm_push_fraction: float = 0.6

    def __post_init__(self) -> None:
        in_range("mass_kg", self.mass_kg, *MASS_RANGE_KG)
        in_range("height_m", self.height_m, *HEIGHT_RANGE_M)
        for name in ("thigh_length_m", "shank_length_m"):
            value = getattr(self, name)
            if value is not None:
                # (to the micrometre: 0.35 x 1.4 m is 0.48999999999999994 in floating point)
                low, high = round(0.15 * self.height_m, 6), round(0.35 * self.height_m, 6)
                in_range(name, value, low, high)
        in_range("arm_push_fraction", self.arm_push_fraction, 0.1, 1.5)

    @property
    def thigh_m(self) -> float:
        """Hip-to-knee length, metres."""
        return self.thigh_length_m or THIGH_LENGTH_PER_H * self.height_m

    @property
    def shank_m(self) -> float:
        """Knee-to-ankle length, metres."""
        return self.shank_length_m or SHANK_LENGTH_PER_H * self.height_m


@dataclass(frozen=True)
class Exoskeleton:
    """Masses of the worn device, kg, per segment and side, crutches included.

    Defaults are in the range of commercial walking exoskeletons (ReWalk Personal and Ekso
    weigh about 20-25 kg) and aluminium forearm crutches (about 0.6 kg each).
    """

    pelvis_kg: float = 7.0
    thigh_kg: float = 4.0
    shank_kg: float = 2.5
    foot_kg: float = 1.0
    crutch_kg: float = 0.6
    hip_torque_nm: float = 110.0
    knee_torque_nm: float = 90.0

    def __post_init__(self) -> None:
        for name in ("pelvis_kg", "thigh_kg", "shank_kg", "foot_kg", "crutch_kg"):
            in_range(name, getattr(self, name), 0.0, 50.0)
        for name in ("hip_torque_nm", "knee_torque_nm"):
            in_range(name, getattr(self, name), *TORQUE_LIMIT_RANGE_NM)

    @property
    def total_kg(self) -> float:
        """All the equipment the patient carries: frame, both legs, both crutches."""
        return self.pelvis_kg + 2 * (self.thigh_kg + self.shank_kg + self.foot_kg + self.crutch_kg)


DEFAULT_DEVICE = Exoskeleton()
"""The device an episode or a job walks in unless a request gives its motors' limits."""


@dataclass(frozen=True)
class Terrain:
    """A plane rising along +x at ``slope_deg`` degrees (``TERRAIN_SLOPE_RANGE_DEG``: uphill,
    or a few degrees downhill if negative), friction coefficient."""

    slope_deg: float = 0.0
    friction: float = 0.9

    def __post_init__(self) -> None:
        in_range("slope_deg", self.slope_deg, *TERRAIN_SLOPE_RANGE_DEG)
        in_range("friction", self.friction, *FRICTION_RANGE)
