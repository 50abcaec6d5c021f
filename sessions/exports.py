"""A saved profile's gait cycle as the exoskeleton takes it (joint angles at 100 Hz), for the
REST API and the live view alike; every export is recorded in the audit log.

A gait that falls within its cycle is never exported: the file would drive a real exoskeleton
through motions that, simulated, ended in a fall (``exportable_cycle``).
"""

from __future__ import annotations

import csv
import io
from typing import Any

from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.patient import Patient as Body
from exogait.models.trajectory import JOINTS, GaitCycle, cycle_spec, gait_cycle_of
from exogait.sessions.stamp import science_stamp

CSV_HEADER = ("t_s", *(f"{j}_rad" for j in JOINTS))


def profile_cycle_spec(profile: Any, body: Body) -> EpisodeSpec:
    """The episode whose first two steps are the profile's gait cycle (``cycle_spec``)."""
    return cycle_spec(
        EpisodeSpec(
            k=profile.k,
            t=profile.t,
            slope_deg=profile.slope_deg,
            n_steps=2,
            fixed_step_m=profile.gait.get("fixed_step_m"),
            patient=body,
        )
    )


class UnstableCycle(ValueError):
    """The profile's gait falls within its gait cycle: nothing to export."""


def exportable_cycle(result: EpisodeResult, profile: Any) -> GaitCycle:
    """The gait cycle of a walked ``profile_cycle_spec`` episode, or ``UnstableCycle`` naming
    the step and the fall criterion when it is not two stable steps."""
    cycle = gait_cycle_of(result)
    if not cycle.stable:
        failed = next((s for s in result.steps if not s.stable), None)
        where = f" (step {failed.index + 1}: {failed.failure})" if failed is not None else ""
        raise UnstableCycle(
            f"profile version {profile.version}'s gait falls within its first gait cycle"
            f"{where}: not exported"
        )
    return cycle


def cycle_csv(cycle: GaitCycle) -> str:
    """One row per sample: time (s) and each joint's angle (rad)."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(CSV_HEADER)
    for i, t in enumerate(cycle.t):
        writer.writerow([f"{t:.3f}", *(f"{cycle.angles[j][i]:.6f}" for j in JOINTS)])
    return out.getvalue()


def walked_for(body: Body) -> dict[str, float | None]:
    """The body a cycle was walked for (the patient's now: a profile keeps the gait, not the
    body, so the same profile exports another cycle after the patient's record changed)."""
    return {
        "mass_kg": body.mass_kg,
        "height_m": body.height_m,
        "thigh_length_m": body.thigh_length_m,
        "shank_length_m": body.shank_length_m,
    }


def cycle_json(cycle: GaitCycle, profile_id: int, body: Body) -> dict[str, Any]:
    """The cycle as the REST API's JSON, with the stamp of the software that walked it and
    the body it was walked for (the file drives an exoskeleton: where it came from travels
    with it)."""
    return {
        "profile_id": profile_id,
        "stamp": science_stamp(),
        "patient": walked_for(body),
        "rate_hz": cycle.rate_hz,
        "stable": cycle.stable,
        "unit": "rad",
        "t": cycle.t.tolist(),
        **{j: cycle.angles[j].tolist() for j in JOINTS},
    }
