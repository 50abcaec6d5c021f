"""The effort figures of an episode (``exogait.models.effort``): measured by physics, the
device's limits held by MuJoCo's actuators, the figures consistent with the per-step metrics."""

from __future__ import annotations

import json
from functools import cache

import pytest

from exogait.models.episode import EpisodeResult, EpisodeSpec, run_episode
from exogait.models.patient import Exoskeleton

REL = 1e-9  # same numbers summed in another order


@cache
def walked(hip_nm: float = 200.0, knee_nm: float = 200.0) -> EpisodeResult:
    device = Exoskeleton(hip_torque_nm=hip_nm, knee_torque_nm=knee_nm)
    return run_episode(EpisodeSpec(n_steps=3, exoskeleton=device, record=False))


def test_a_limited_motor_saturates_at_its_limit_and_never_beyond() -> None:
    """The documented gait asks about 90 N m of a 200 N m knee on 12 degrees; a 40 N m knee
    gives 40 and no more, because the servo's force range clips it (not a check afterwards)."""
    free = walked()
    assert free.effort.peak_torque_nm["knee"] > 60.0  # the demand exceeds the limit below
    limited = walked(knee_nm=40.0)
    peak = limited.effort.peak_torque_nm["knee"]
    assert 0.99 * 40.0 <= peak <= 40.0 * (1 + REL), peak
    assert free.effort.peak_torque_nm["hip"] <= 200.0 * (1 + REL)


def test_rms_is_below_the_peak_and_the_arm_within_the_patients_strength() -> None:
    r = walked()
    for joint in ("hip", "knee"):
        assert 0.0 < r.effort.rms_torque_nm[joint] <= r.effort.peak_torque_nm[joint]
    arm = r.spec.patient.arm_push_fraction
    assert 0.0 < r.peak_arm_push_bw <= arm * (1 + REL)


def test_the_figures_agree_with_the_steps_and_the_distance() -> None:
    """The crutch impulse is the steps' mean loads times their durations; the speed is the
    trunk advance over the time walked; per metre and per weight as their docstrings say."""
    r = walked()
    impulse = sum(s.crutch_load_n * s.duration_s for s in r.steps)
    assert r.effort.crutch_impulse_n_s == pytest.approx(impulse, rel=1e-6)  # ticks * dt
    assert r.speed_m_s == pytest.approx(r.trunk_advance_m / r.sim_time_s, rel=REL)
    per_metre = impulse / (r.body_mass_kg * 9.81) / r.trunk_advance_m
    assert r.crutch_impulse_bw_s_per_m == pytest.approx(per_metre, rel=1e-6)


def test_metrics_carry_the_figures_as_strict_json() -> None:
    data = json.loads(json.dumps(walked().metrics(), allow_nan=False))
    assert set(data["peak_torque_nm"]) == set(data["rms_torque_nm"]) == {"hip", "knee"}
    for key in ("speed_m_s", "crutch_impulse_bw_s_per_m", "peak_arm_push_bw"):
        assert data[key] > 0, key
