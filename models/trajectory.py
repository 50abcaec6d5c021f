"""Joint trajectories of one gait cycle, for the exoskeleton's own controller."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from exogait.models.episode import EpisodeResult, EpisodeSpec, heha_of, run_episode

JOINTS = ("hip_r", "knee_r", "hip_l", "knee_l")


@dataclass(frozen=True)
class GaitCycle:
    """Hip and knee angles (rad) of one gait cycle (a right and a left step) at ``rate_hz``."""

    rate_hz: float
    t: np.ndarray
    angles: dict[str, np.ndarray]
    stable: bool


def cycle_spec(spec: EpisodeSpec) -> EpisodeSpec:
    """The episode of one gait cycle of ``spec``: its first two steps, every tick recorded."""
    return replace(spec, n_steps=2, record=True, record_every_ticks=1)


def gait_cycle_of(result: EpisodeResult) -> GaitCycle:
    """The joint angles of a walked ``cycle_spec`` episode at 100 Hz (see ``gait_cycle``)."""
    spec = result.spec
    if spec.n_steps != 2 or result.motion is None or spec.record_every_ticks != 1:
        raise ValueError("gait_cycle_of needs the result of a cycle_spec episode")
    heha = heha_of(spec)
    motion = result.motion
    t = np.round(motion.t - motion.t[0], 9)  # s: 0.01, not 0.010000000000000009
    angles = {j: motion.qpos[:, heha.qpos_adr[j]].copy() for j in JOINTS}
    dt = float(np.median(np.diff(t)))
    return GaitCycle(rate_hz=round(1.0 / dt), t=t, angles=angles, stable=result.m == 2)


def gait_cycle(spec: EpisodeSpec) -> GaitCycle:
    """Walk the first two steps of ``spec`` by physics and return their joint angles at 100 Hz.

    The angles are those the simulated exoskeleton reached (not its targets), sampled every
    control tick (10 ms). The first two steps swing the right and then the left leg: one cycle.
    """
    return gait_cycle_of(run_episode(cycle_spec(spec)))
