"""The perturbed episodes of a certification (``models/perturbation.py``): the issue's defaults,
bad sizes refused, one spec per seed bit for bit, and draws that change the physics."""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import numpy as np
import pytest

from exogait.models.episode import EpisodeSpec, heha_of, run_episode
from exogait.models.patient import Patient, Terrain
from exogait.models.perturbation import Perturbation, perturbed


def test_the_defaults_are_the_issues() -> None:
    p = Perturbation()
    assert (p.crutch_sd_m, p.slope_error_deg, p.friction_range, p.mass_error) == (
        0.01,
        2.0,
        (0.7, 0.9),
        0.10,
    )
    assert (
        p.describe()
        == "crutch jitter 0.01 m SD, slope error +-2 deg, friction 0.7-0.9, mass +-10 %"
    )
    assert Perturbation.crutch_only(0.002).describe() == "crutch jitter 0.002 m SD"
    assert not p.perturbs_nothing
    assert Perturbation(0.0, 0.0, (0.8, 0.8), 0.0).perturbs_nothing
    assert not Perturbation(0.0, 0.0, (0.7, 0.8), 0.0).perturbs_nothing


@pytest.mark.parametrize(
    ("fields", "says"),
    [
        ({"crutch_sd_m": -0.01}, "crutch_sd_m must be >= 0, got -0.01"),
        ({"crutch_sd_m": math.nan}, "crutch_sd_m must be finite"),
        ({"crutch_sd_m": 0.2}, "crutch_sd_m must be in [0, 0.05], got 0.2"),
        ({"slope_error_deg": -1.0}, "slope_error_deg must be >= 0, got -1"),
        ({"slope_error_deg": 6.0}, "slope_error_deg must be in [0, 5], got 6"),
        ({"friction_range": (0.0, 0.9)}, "friction_range must be in [0.1, 2], got 0"),
        ({"friction_range": (-0.5, 0.9)}, "friction_range must be in [0.1, 2], got -0.5"),
        ({"friction_range": (0.9, 0.7)}, "friction_range must run from the lowest to the highest"),
        ({"friction_range": (0.7, 0.8, 0.9)}, "friction_range must be (lowest, highest)"),
        ({"friction_range": (0.7, math.inf)}, "friction_range must be finite"),
        ({"mass_error": -0.1}, "mass_error must be >= 0, got -0.1"),
        ({"mass_error": 0.5}, "mass_error must be in [0, 0.5), got 0.5"),
        ({"mass_error": None}, "mass_error must be a number"),
    ],
)
def test_a_perturbation_that_makes_no_sense_is_refused(fields: dict, says: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(says)):
        Perturbation(**fields)


def test_one_seed_gives_one_spec_bit_for_bit_and_seeds_differ() -> None:
    base = EpisodeSpec(n_steps=10)
    p = Perturbation()
    first = perturbed(base, p, 7)
    again = perturbed(base, p, 7)
    assert first == again and repr(first) == repr(again)  # float fields equal to the bit
    assert (first.seed, first.crutch_jitter_m, first.record) == (7, 0.01, False)
    assert (first.k, first.t, first.slope_deg, first.n_steps) == (1.53, 0.07, 12.0, 10)
    draws = [perturbed(base, p, s) for s in range(200)]
    assert len({(d.slope_error_deg, d.friction, d.patient.mass_kg) for d in draws}) == 200
    errors = np.array([d.slope_error_deg for d in draws])
    friction = np.array([d.friction for d in draws])
    mass = np.array([d.patient.mass_kg for d in draws])
    # Uniform over the whole ranges: within them, and reaching near both ends.
    assert -2.0 <= errors.min() < -1.9 and 1.9 < errors.max() <= 2.0
    assert 0.7 <= friction.min() < 0.71 and 0.89 < friction.max() <= 0.9
    assert 67.5 <= mass.min() < 68.5 and 81.5 < mass.max() <= 82.5
    # Independent of each other and of the controller's stream (seeded by the seed alone).
    assert abs(np.corrcoef(errors, friction)[0, 1]) < 0.2
    jitter = [np.random.default_rng(s).normal() for s in range(200)]
    assert abs(np.corrcoef(errors, jitter)[0, 1]) < 0.2


def test_the_same_seed_draws_the_same_relative_errors_under_another_perturbation() -> None:
    base = EpisodeSpec()
    small = perturbed(base, Perturbation(slope_error_deg=1.0, mass_error=0.05), 3)
    large = perturbed(base, Perturbation(slope_error_deg=2.0, mass_error=0.10), 3)
    assert large.slope_error_deg == pytest.approx(2 * small.slope_error_deg)
    assert large.patient.mass_kg - 75 == pytest.approx(2 * (small.patient.mass_kg - 75))


def test_crutch_jitter_alone_leaves_the_planned_world() -> None:
    base = EpisodeSpec(friction=0.8, patient=Patient(mass_kg=60.0))
    spec = perturbed(base, Perturbation.crutch_only(0.002), 5)
    assert spec == dataclasses.replace(base, seed=5, crutch_jitter_m=0.002, record=False)


def test_a_mass_error_that_leaves_the_human_range_is_refused() -> None:
    heavy = EpisodeSpec(patient=Patient(mass_kg=140.0))
    says = "mass_error must keep the patient's 140 kg within [35, 150] kg: 0.1 gives 126.0-154.0 kg"
    with pytest.raises(ValueError, match="^" + re.escape(says)):
        perturbed(heavy, Perturbation(), 0)
    assert perturbed(heavy, Perturbation(mass_error=0.07), 0).patient.mass_kg <= 150.0
    light = EpisodeSpec(patient=Patient(mass_kg=36.0))
    with pytest.raises(ValueError, match="^mass_error must keep"):
        perturbed(light, Perturbation(), 0)


def test_a_seed_must_be_one_a_check_can_take() -> None:
    with pytest.raises(ValueError, match="^seed must be >= 0"):
        perturbed(EpisodeSpec(), Perturbation(), -1)
    with pytest.raises(ValueError, match="^seed must be at most 2147483647"):
        perturbed(EpisodeSpec(), Perturbation(), 2**31)


def test_the_terrain_is_built_with_the_true_slope_and_friction_and_the_plan_keeps_its_own() -> None:
    spec = EpisodeSpec(n_steps=2, slope_error_deg=2.0, friction=0.7, record=False)
    heha = heha_of(spec)
    assert heha.terrain == Terrain(14.0, 0.7) == spec.terrain
    ground = heha.model.geom(heha.ground_geom)
    normal = np.zeros(9)
    mujoco.mju_quat2Mat(normal, ground.quat)
    assert math.degrees(math.acos(normal[8])) == pytest.approx(14.0)  # its z axis, tilted
    assert ground.friction[0] == pytest.approx(0.7)
    result = run_episode(spec)
    for step in result.steps:  # eq. (2) plans for the planned 12 degrees
        assert step.h_m == pytest.approx(step.g_m * math.tan(math.radians(12.0)))


def test_friction_and_slope_error_change_the_physics() -> None:
    def walked(**fields: float) -> dict:
        return run_episode(EpisodeSpec(n_steps=2, record=False, **fields)).metrics()

    planned = walked()
    for fields in ({"friction": 0.7}, {"slope_error_deg": 2.0}, {"slope_error_deg": -2.0}):
        other = walked(**fields)
        assert other["cost"] != planned["cost"], fields
        assert other["trunk_advance_m"] != planned["trunk_advance_m"], fields
    assert walked(friction=0.9) == planned  # the model's own friction is 0.9


def test_a_flat_plan_may_be_walked_a_little_downhill() -> None:
    """The true slope is not clamped to the planned range: a 0-degree plan's errors are
    downhill half the time, and the terrain takes them."""
    base = EpisodeSpec(slope_deg=0.0, n_steps=3, record=False)
    downhill = next(s for s in (perturbed(base, Perturbation(), i) for i in range(10))
                    if s.slope_error_deg < 0)  # fmt: skip
    assert downhill.terrain.slope_deg < 0 and heha_of(downhill).terrain.slope_deg < 0
    assert run_episode(dataclasses.replace(downhill, slope_error_deg=-2.0)).m == 3
    with pytest.raises(ValueError, match=r"^slope_deg must be in \[0, 20\], got -1$"):
        EpisodeSpec(slope_deg=-1.0)  # a plan is never downhill
    with pytest.raises(ValueError, match=r"^slope_error_deg must be in \[-5, 5\], got 6$"):
        EpisodeSpec(slope_error_deg=6.0)
