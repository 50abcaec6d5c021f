"""The episode in words (``web.panels.steps``): the summary line and the step table."""

from __future__ import annotations

import pytest

from exogait.models.episode import EpisodeSpec, run_episode
from exogait.web.panels.steps import effort_line, episode_summary, step_table

SHORT = EpisodeSpec(k=1.53, t=0.13, slope_deg=6.0, n_steps=2)


def test_the_step_table_says_whose_weight_its_percentages_are_of() -> None:
    """A clinician reads "% BW" as the patient's own weight; the model's is the whole HEHA's."""
    result = run_episode(SHORT)
    total = result.body_mass_kg
    assert total > SHORT.patient.mass_kg + 5  # the exoskeleton is in it
    step = result.steps[0]
    assert step.crutch_load_bw == pytest.approx(step.crutch_load_n / (total * 9.81))
    table = step_table(result)
    assert (
        f"%BW is of patient and exoskeleton together ({total:.0f} kg, the weight legs and "
        f"crutches carry); of the patient's own 75 kg it is {total / 75:.2f} times as much."
    ) in table


def test_the_step_table_ends_with_what_the_gait_asks_against_the_devices_limits() -> None:
    result = run_episode(SHORT)
    peak = result.effort.peak_torque_nm
    assert step_table(result).endswith(effort_line(result))
    device = result.spec.exoskeleton  # the default: 110 / 90 N m
    assert f"knee {peak['knee']:.0f} of {device.knee_torque_nm:g} N·m" in effort_line(result)
    assert f"hip {peak['hip']:.0f} of {device.hip_torque_nm:g} N·m" in effort_line(result)
    assert f"Speed {result.speed_m_s:.3f} m/s" in effort_line(result)


def test_the_summary_says_when_no_step_was_stable_to_average_the_load_over() -> None:
    falls = run_episode(EpisodeSpec(fixed_step_m=0.6, slope_deg=18.0, n_steps=2, record=False))
    assert falls.m == 0, falls.m  # (test_episode.py: an absurd gait falls by physics)
    summary = episode_summary(falls)
    assert "**0/2** stable steps, no stable step to average the crutch load over — stopped: " in (
        summary
    )
    walks = run_episode(SHORT)
    assert f"mean crutch load {walks.mean_crutch_load_n:.1f} N over the stable steps" in (
        episode_summary(walks)
    )
