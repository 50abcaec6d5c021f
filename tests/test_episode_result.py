"""What an episode produced: the per-step metrics, their means and the JSON-ready metrics."""

import json
import math

import numpy as np
from test_episode import walk

from exogait.models.effort import Effort
from exogait.models.episode import EpisodeSpec
from exogait.models.episode_result import EpisodeResult, StepMetrics


def step(index: int, stable: bool, load_n: float, vp: float) -> StepMetrics:
    return StepMetrics(
        index=index,
        swing_side="r" if index % 2 == 0 else "l",
        stable=stable,
        crutch_load_n=load_n,
        crutch_load_bw=load_n / 1000.0,
        pitch_variance_deg2=vp,
        z_com_m=0.8,
        lean_m=math.nan if not stable else 0.05,
        g_m=0.09,
        h_m=0.01,
        duration_s=3.0,
        landing_error_m=math.nan if not stable else 0.01,
        shortfall_m=0.0 if stable else 0.02,
        swing_ground_contact_s=0.0,
        crutch_impulse_n_s=60.0,
        positive_work_j=20.0,
        advance_m=0.08,
        failure=None if stable else "pelvis too low",
    )


def result(steps: list[StepMetrics]) -> EpisodeResult:
    return EpisodeResult(
        spec=EpisodeSpec(n_steps=3, record=False),
        steps=steps,
        m=sum(s.stable for s in steps),
        cost=1.5,
        step_costs=np.array([0.1, 0.7, 0.7]),
        fall=None if all(s.stable for s in steps) else steps[-1].failure,
        fall_time_s=None,
        body_mass_kg=90.0,
        trunk_advance_m=0.2,
        sim_time_s=7.0,
        motion=None,
        swing_paths=[],
        effort=Effort(
            {"hip": 90.0, "knee": 80.0}, {"hip": 30.0, "knee": 20.0}, 700.0, 250.0, 180.0
        ),
    )


def test_means_are_over_the_stable_steps_only() -> None:
    r = result([step(0, True, 200.0, 1.0), step(1, True, 300.0, 3.0), step(2, False, 900.0, 50.0)])
    assert r.mean_crutch_load_n == 250.0
    assert r.mean_pitch_variance_deg2 == 2.0


def test_metrics_turn_what_is_not_a_number_into_null() -> None:
    r = result([step(0, False, 900.0, 50.0)])
    assert math.isnan(r.mean_crutch_load_n) and math.isnan(r.mean_pitch_variance_deg2)
    data = json.loads(json.dumps(r.metrics(), allow_nan=False))
    assert data["mean_crutch_load_n"] is None and data["mean_pitch_variance_deg2"] is None
    assert data["steps"][0]["lean_m"] is None and data["steps"][0]["landing_error_m"] is None
    assert data["step_costs"] == [0.1, 0.7, 0.7]
    assert (data["n_steps"], data["m"], data["cost_form"]) == (3, 0, "per_metre")


def test_metrics_are_json_ready() -> None:
    data = json.loads(json.dumps(walk(0.0, 6).metrics()))
    assert data["m"] == 6 and len(data["steps"]) == 6
    assert set(data["steps"][0]) >= {
        "stable",
        "crutch_load_n",
        "crutch_load_bw",
        "pitch_variance_deg2",
        "z_com_m",
        "g_m",
        "h_m",
        "duration_s",
    }
