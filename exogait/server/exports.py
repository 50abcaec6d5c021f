"""A saved profile's gait cycle as the exoskeleton takes it (joint angles at 100 Hz), for the
REST API and the live view alike; every export is recorded in the audit log."""

from __future__ import annotations

import csv
import io
from typing import Any

from exogait.models.episode import EpisodeSpec
from exogait.models.patient import Patient as Body
from exogait.models.trajectory import JOINTS, GaitCycle, cycle_spec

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


def cycle_csv(cycle: GaitCycle) -> str:
    """One row per sample: time (s) and each joint's angle (rad)."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(CSV_HEADER)
    for i, t in enumerate(cycle.t):
        writer.writerow([f"{t:.3f}", *(f"{cycle.angles[j][i]:.6f}" for j in JOINTS)])
    return out.getvalue()


def cycle_json(cycle: GaitCycle, profile_id: int) -> dict[str, Any]:
    return {
        "profile_id": profile_id,
        "rate_hz": cycle.rate_hz,
        "stable": cycle.stable,
        "unit": "rad",
        "t": cycle.t.tolist(),
        **{j: cycle.angles[j].tolist() for j in JOINTS},
    }
