"""Eq. (7): the paper's raw form by hand, and the normalised form's falls-dominate property."""

import numpy as np
import pytest

from exogait.models.cost import (
    GRAVITY_M_S2,
    PITCH_VARIANCE_REF_DEG2,
    CostWeights,
    StepCostInput,
    episode_cost,
    step_costs,
)

MASS_KG = 75.0


def test_paper_form_equals_hand_computation() -> None:
    steps = [
        StepCostInput(True, 600.0, 4.0),
        StepCostInput(True, 500.0, 2.0),
        StepCostInput(True, 400.0, 3.0),
        StepCostInput(False, 900.0, 50.0),
    ]
    w = CostWeights(0.5, 0.2, 0.3)
    # N = 6, m = 3: 0.5 * 3 + 0.2/3 * 1500 + 0.3/3 * 9
    expected = 0.5 * 3 + 0.2 / 3 * 1500.0 + 0.3 / 3 * 9.0
    assert episode_cost(steps, 6, w, form="paper") == pytest.approx(expected, rel=1e-12)


def test_paper_form_first_step_fall_has_no_comfort_terms() -> None:
    steps = [StepCostInput(False, 600.0, 4.0)]
    assert episode_cost(steps, 6, form="paper") == pytest.approx(6 / 3)


def test_step_costs_sum_to_episode_cost() -> None:
    rng = np.random.default_rng(1)
    for form in ("paper", "normalised"):
        steps = [StepCostInput(True, float(f), float(v)) for f, v in rng.uniform(0, 500, (4, 2))]
        c = step_costs(steps, 6, form=form, body_mass_kg=MASS_KG)
        assert c.shape == (6,)
        assert c.sum() == pytest.approx(episode_cost(steps, 6, form=form, body_mass_kg=MASS_KG))


def test_normalised_terms_are_fractions_of_body_weight_and_reference() -> None:
    load = 0.4 * MASS_KG * GRAVITY_M_S2
    steps = [StepCostInput(True, load, 0.25 * PITCH_VARIANCE_REF_DEG2)] * 6
    r = episode_cost(steps, 6, CostWeights(1, 1, 1), body_mass_kg=MASS_KG)
    assert r == pytest.approx(0.4 + 0.25)


def _random_episode(rng: np.random.Generator, n: int, falls: bool) -> list[StepCostInput]:
    # Loads up to 3 body weights and variances up to 10x the reference: beyond anything physical,
    # so the property is checked well past the range the capping has to handle.
    taken = int(rng.integers(0, n)) + 1 if falls else n
    steps = [
        StepCostInput(
            True,
            float(rng.uniform(0, 3 * MASS_KG * GRAVITY_M_S2)),
            float(rng.uniform(0, 10 * PITCH_VARIANCE_REF_DEG2)),
        )
        for _ in range(taken)
    ]
    if falls:
        last = steps[-1]
        steps[-1] = StepCostInput(False, last.crutch_load_n, last.pitch_variance_deg2)
    return steps


@pytest.mark.parametrize("n_steps", [1, 6, 10])
def test_normalised_every_fall_costs_more_than_every_completed_gait(n_steps: int) -> None:
    rng = np.random.default_rng(7)
    completed = [
        episode_cost(_random_episode(rng, n_steps, False), n_steps, body_mass_kg=MASS_KG)
        for _ in range(2000)
    ]
    fallen = [
        episode_cost(_random_episode(rng, n_steps, True), n_steps, body_mass_kg=MASS_KG)
        for _ in range(2000)
    ]
    assert min(fallen) > max(completed)


def test_paper_form_lacks_the_property() -> None:
    """Why the normalised form is the default: raw newtons let an early fall look cheap."""
    walk = [StepCostInput(True, 360.0, 3.0)] * 6
    fall = [StepCostInput(False, 0.0, 0.0)]
    assert episode_cost(fall, 6, form="paper") < episode_cost(walk, 6, form="paper")
    assert episode_cost(fall, 6, body_mass_kg=MASS_KG) > episode_cost(walk, 6, body_mass_kg=MASS_KG)


def test_weights_parse() -> None:
    assert CostWeights.parse("1, 0.5,0") == CostWeights(1.0, 0.5, 0.0)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: CostWeights(-1, 1, 1), "w1"),
        (lambda: CostWeights(1, float("nan"), 1), "w2"),
        (lambda: CostWeights(0, 0, 0), "all be zero"),
        (lambda: CostWeights.parse("1,2"), "three numbers"),
        (lambda: CostWeights.parse("1,x,2"), "w2"),
        (lambda: episode_cost([], 0), "n_steps"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)] * 3, 2), "more than n_steps"),
        (lambda: episode_cost([StepCostInput(True, -1, 1)], 2, form="paper"), "crutch_load_n"),
        (lambda: episode_cost([StepCostInput(True, 1, np.inf)], 2, form="paper"), "pitch_var"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)], 2), "body_mass_kg"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)], 2, form="raw"), "form"),
    ],
)
def test_bad_input_names_the_argument(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_failed_step_is_graded_by_its_shortfall() -> None:
    def cost(shortfall: float) -> float:
        steps = [StepCostInput(True, 200.0, 2.0), StepCostInput(False, 0.0, 0.0, shortfall)]
        return episode_cost(steps, 6, body_mass_kg=MASS_KG)

    assert cost(0.0) < cost(0.1) < cost(0.2) < cost(0.3)
    assert cost(0.3) == cost(1.0)  # capped at SHORTFALL_REF_M
    assert cost(0.3) - cost(0.0) == pytest.approx(1.0)  # at most w1 + w2 + w3 more
    # the paper's raw form is eq. (7) as printed: no grading
    raw = [StepCostInput(False, 0.0, 0.0, 0.25)]
    assert episode_cost(raw, 6, form="paper") == pytest.approx(6 / 3)


def test_falls_dominate_whatever_the_shortfall() -> None:
    rng = np.random.default_rng(3)
    completed = max(
        episode_cost(_random_episode(rng, 6, False), 6, body_mass_kg=MASS_KG) for _ in range(500)
    )
    for _ in range(500):
        steps = _random_episode(rng, 6, True)
        last = steps[-1]
        steps[-1] = StepCostInput(False, last.crutch_load_n, last.pitch_variance_deg2, 0.0)
        assert episode_cost(steps, 6, body_mass_kg=MASS_KG) > completed
