"""Sagittal-plane inverse kinematics of the HEHA's legs and crutches.

Angles follow ``heha.py``: world angles are measured from the downward vertical, positive
forward; trunk pitch is positive leaning forward. A thigh's world angle is hip - pitch, a
shank's is hip - knee - pitch.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class LegAngles(NamedTuple):
    """Hip flexion and knee flexion, radians, and whether the target was out of reach (a named
    tuple, cheap to make: the controller solves one per leg every tick)."""

    hip: float
    knee: float
    reached: bool


def leg_ik(
    hip_xz: tuple[float, float],
    ankle_xz: tuple[float, float],
    thigh_m: float,
    shank_m: float,
    pitch_rad: float,
    max_extension: float = 0.999,
) -> LegAngles:
    """Hip and knee angles that put the ankle at ``ankle_xz`` from a hip at ``hip_xz`` (m).

    The knee bends backward, as a knee does. A target beyond ``max_extension`` of the full leg
    length is pulled in along the hip-ankle line, so the leg straightens toward it.
    """
    dx = ankle_xz[0] - hip_xz[0]
    dz = ankle_xz[1] - hip_xz[1]
    reach = math.hypot(dx, dz)
    longest = max_extension * (thigh_m + shank_m)
    shortest = abs(thigh_m - shank_m) + 1e-3
    reached = shortest <= reach <= longest
    reach = min(max(reach, shortest), longest)
    cos_inner = (thigh_m**2 + shank_m**2 - reach**2) / (2 * thigh_m * shank_m)
    knee = math.pi - math.acos(max(-1.0, min(1.0, cos_inner)))
    line = math.atan2(dx, -dz)
    thigh_world = line + math.atan2(shank_m * math.sin(knee), thigh_m + shank_m * math.cos(knee))
    return LegAngles(hip=thigh_world + pitch_rad, knee=knee, reached=reached)


def ankle_position(
    hip_xz: tuple[float, float],
    hip_rad: float,
    knee_rad: float,
    thigh_m: float,
    shank_m: float,
    pitch_rad: float,
) -> tuple[float, float]:
    """Forward kinematics: the ankle (x, z) of a leg, metres."""
    thigh_world = hip_rad - pitch_rad
    shank_world = thigh_world - knee_rad
    x = hip_xz[0] + thigh_m * math.sin(thigh_world) + shank_m * math.sin(shank_world)
    z = hip_xz[1] - thigh_m * math.cos(thigh_world) - shank_m * math.cos(shank_world)
    return x, z


class CrutchPose(NamedTuple):
    """Shoulder angle (rad) and shoulder-to-tip length (m) that put a crutch tip on a target."""

    shoulder: float
    length: float


def crutch_ik(
    shoulder_xz: tuple[float, float],
    tip_xz: tuple[float, float],
    pitch_rad: float,
    splay_rad: float,
) -> CrutchPose:
    """Shoulder angle and crutch length for a tip target; the crutch is splayed by ``splay_rad``."""
    dx = tip_xz[0] - shoulder_xz[0]
    dz = tip_xz[1] - shoulder_xz[1]
    return CrutchPose(
        shoulder=math.atan2(dx, -dz) + pitch_rad,
        length=math.hypot(dx, dz) / math.cos(splay_rad),
    )
