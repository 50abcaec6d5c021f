"""The HEHA's segment lengths per patient, metres, and its two sides.

Winter's fractions of the body height (``patient.py``) unless the patient's leg segments were
measured; the crutch's rest length is fitted to the standing posture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exogait.models.patient import (
    ANKLE_HEIGHT_PER_H,
    FOOT_LENGTH_PER_H,
    HIP_HEIGHT_PER_H,
    HIP_JOINT_SPACING_PER_H,
    SHOULDER_HEIGHT_PER_H,
    SHOULDER_WIDTH_PER_H,
    Patient,
)

SIDES = ("r", "l")
SIDE_SIGN = {"r": -1.0, "l": 1.0}  # y is to the patient's left
CRUTCH_SPLAY_RAD = math.radians(8.0)  # crutch tips a little outside the shoulders


@dataclass(frozen=True)
class Geometry:
    """Lengths of the built model, metres, in the trunk frame (origin midway between hips)."""

    thigh: float
    shank: float
    ankle_height: float
    foot_length: float
    hip_y: float
    shoulder_y: float
    shoulder_z: float
    crutch_rest_length: float
    crutch_splay: float = CRUTCH_SPLAY_RAD

    @property
    def leg_length(self) -> float:
        """Hip to ankle with the knee straight."""
        return self.thigh + self.shank


def geometry_of(patient: Patient) -> Geometry:
    """Segment geometry of a patient (Winter's fractions unless measured lengths are given)."""
    h = patient.height_m
    shoulder_z = (SHOULDER_HEIGHT_PER_H - HIP_HEIGHT_PER_H) * h
    ankle_height = ANKLE_HEIGHT_PER_H * h
    # The crutch's rest length puts its tip on flat ground 0.3 m ahead of the ankles when the
    # patient stands with the knees slightly bent, so the reach joint starts mid-range.
    standing_hip_z = ankle_height + 0.99 * (patient.thigh_m + patient.shank_m)
    drop = standing_hip_z + shoulder_z
    rest = math.hypot(0.3, drop) / math.cos(CRUTCH_SPLAY_RAD)
    return Geometry(
        thigh=patient.thigh_m,
        shank=patient.shank_m,
        ankle_height=ankle_height,
        foot_length=FOOT_LENGTH_PER_H * h,
        hip_y=0.5 * HIP_JOINT_SPACING_PER_H * h,
        shoulder_y=0.5 * SHOULDER_WIDTH_PER_H * h,
        shoulder_z=shoulder_z,
        crutch_rest_length=rest,
    )
