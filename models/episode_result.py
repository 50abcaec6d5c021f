"""What an episode produced: per-step metrics (r_i of eq. 8, Vp), the motion, the cost of eq. (7).

The metrics are those of Sect. 3 and Table 3: r_i, the mean crutch normal force of step i
(N, and as a fraction of body weight), and Vp, the variance of the trunk pitch over the step
(deg^2); the means over the stable steps are the episode's. ``metrics()`` gives them all as
plain numbers for JSON and storage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from exogait.models.cost import GRAVITY_M_S2 as GRAVITY
from exogait.models.effort import Effort

if TYPE_CHECKING:
    from exogait.models.episode import EpisodeSpec


@dataclass(frozen=True)
class StepMetrics:
    """Per-step metrics (Sect. 3): r_i of eq. (8), Vp, the goal, and how the step ended.

    ``lean_m`` is how far the CoM was ahead of the stance ankle at swing start (NaN if the
    swing never started): in single support the crutches hold the moment of that lean.
    """

    index: int
    swing_side: str
    stable: bool
    crutch_load_n: float
    crutch_load_bw: float
    pitch_variance_deg2: float
    z_com_m: float
    lean_m: float
    g_m: float
    h_m: float
    duration_s: float
    landing_error_m: float
    shortfall_m: float
    swing_ground_contact_s: float
    crutch_impulse_n_s: float
    """The crutches' impulse over the step, N s."""
    positive_work_j: float
    """The exoskeleton motors' positive work over the step, J (``effort.py``)."""
    advance_m: float
    """How far the trunk advanced over the step, m."""
    failure: str | None = None


@dataclass(frozen=True)
class Motion:
    """The recorded motion for playback, per frame: time (s), qpos (n, nq), phase, step index,
    crutch normal forces (n, 2) right and left (N), and the whole-body CoM (n, 3) (m)."""

    t: np.ndarray
    qpos: np.ndarray
    phase: np.ndarray
    step: np.ndarray
    crutch_force: np.ndarray
    com: np.ndarray


@dataclass(frozen=True)
class EpisodeResult:
    """What an episode produced."""

    spec: EpisodeSpec
    steps: list[StepMetrics]
    m: int
    cost: float
    step_costs: np.ndarray
    fall: str | None
    fall_time_s: float | None
    body_mass_kg: float
    trunk_advance_m: float
    sim_time_s: float
    motion: Motion | None
    swing_paths: list[np.ndarray]
    effort: Effort

    @property
    def speed_m_s(self) -> float:
        """Trunk advance over the time the steps took, m/s (NaN if no time passed)."""
        return self.trunk_advance_m / self.sim_time_s if self.sim_time_s > 0 else float("nan")

    @property
    def crutch_impulse_bw_s_per_m(self) -> float:
        """The crutches' impulse per metre of trunk advance, in body weights (patient and
        exoskeleton) times seconds per metre; NaN if the trunk did not advance."""
        if self.trunk_advance_m <= 0:
            return float("nan")
        weight_n = self.body_mass_kg * GRAVITY
        return self.effort.crutch_impulse_n_s / weight_n / self.trunk_advance_m

    @property
    def positive_work_bw_per_m(self) -> float:
        """The motors' positive work per metre of trunk advance and body weight (J / (N m):
        a mechanical cost of transport); NaN if the trunk did not advance."""
        if self.trunk_advance_m <= 0:
            return float("nan")
        return self.effort.positive_work_j / (self.body_mass_kg * GRAVITY) / self.trunk_advance_m

    @property
    def peak_arm_push_bw(self) -> float:
        """One arm's largest push along its crutch, in the patient's own body weights (the
        arms' limit, ``Patient.arm_push_fraction``, is a fraction of it)."""
        return self.effort.peak_arm_push_n / (self.spec.patient.mass_kg * GRAVITY)

    @property
    def mean_crutch_load_n(self) -> float:
        """Mean of r_i over the stable steps (N); NaN when no step was stable."""
        loads = [s.crutch_load_n for s in self.steps if s.stable]
        return float(np.mean(loads)) if loads else float("nan")

    @property
    def mean_pitch_variance_deg2(self) -> float:
        """Mean of Vp over the stable steps (deg^2); NaN when no step was stable."""
        values = [s.pitch_variance_deg2 for s in self.steps if s.stable]
        return float(np.mean(values)) if values else float("nan")

    def metrics(self) -> dict[str, object]:
        """The episode's metrics as plain numbers (no motion), for JSON and storage."""

        def number(x: float) -> float | None:
            return None if not math.isfinite(x) else float(x)

        return {
            "n_steps": self.spec.n_steps,
            "m": self.m,
            "cost": self.cost,
            "cost_form": self.spec.cost_form,
            "step_costs": [float(c) for c in self.step_costs],
            "fall": self.fall,
            "fall_time_s": self.fall_time_s,
            "body_mass_kg": self.body_mass_kg,
            "mean_crutch_load_n": number(self.mean_crutch_load_n),
            "mean_pitch_variance_deg2": number(self.mean_pitch_variance_deg2),
            "trunk_advance_m": self.trunk_advance_m,
            "sim_time_s": self.sim_time_s,
            "speed_m_s": number(self.speed_m_s),
            "peak_torque_nm": dict(self.effort.peak_torque_nm),
            "rms_torque_nm": dict(self.effort.rms_torque_nm),
            "crutch_impulse_bw_s_per_m": number(self.crutch_impulse_bw_s_per_m),
            "peak_arm_push_bw": self.peak_arm_push_bw,
            "positive_work_j": self.effort.positive_work_j,
            "positive_work_bw_per_m": number(self.positive_work_bw_per_m),
            "steps": [
                {key: (number(v) if isinstance(v, float) else v) for key, v in vars(st).items()}
                for st in self.steps
            ],
        }
