"""Joint trajectories of one gait cycle, for the exoskeleton's own controller."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from exogait.models.episode import EpisodeSpec, heha_for, run_episode

JOINTS = ("hip_r", "knee_r", "hip_l", "knee_l")


@dataclass(frozen=True)
class GaitCycle:
    """Hip and knee angles (rad) of one gait cycle (a right and a left step) at ``rate_hz``."""

    rate_hz: float
    t: np.ndarray
    angles: dict[str, np.ndarray]
    stable: bool


def gait_cycle(spec: EpisodeSpec) -> GaitCycle:
    """Walk the first two steps of ``spec`` by physics and return their joint angles at 100 Hz.

    The angles are those the simulated exoskeleton reached (not its targets), sampled every
    control tick (10 ms). The first two steps swing the right and then the left leg: one cycle.
    """
    cycle_spec = replace(spec, n_steps=2, record=True, record_every_ticks=1)
    result = run_episode(cycle_spec)
    heha = heha_for(spec.patient, float(spec.slope_deg))
    motion = result.motion
    assert motion is not None
    t = motion.t - motion.t[0]
    angles = {j: motion.qpos[:, heha.qpos_adr[j]].copy() for j in JOINTS}
    dt = float(np.median(np.diff(t)))
    return GaitCycle(rate_hz=round(1.0 / dt), t=t, angles=angles, stable=result.m == 2)
