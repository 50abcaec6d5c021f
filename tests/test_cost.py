"""The cost: eq. (7) in the paper's raw form by hand, the normalised and per-metre forms'
falls-dominate property, the per-metre terms by hand."""

import dataclasses

import numpy as np
import pytest

from exogait.models.cost import (
    EQ7_WEIGHTS,
    GRAVITY_M_S2,
    IMPULSE_REF_BW_S_PER_M,
    PITCH_VARIANCE_REF_DEG2,
    WORK_REF,
    CostWeights,
    StepCostInput,
    default_weights,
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
    w = CostWeights(0.5, 0.2, 0.3, 0.0)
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
    r = episode_cost(steps, 6, CostWeights(1, 1, 1, 0), "normalised", body_mass_kg=MASS_KG)
    assert r == pytest.approx(0.4 + 0.25)


def _random_episode(rng: np.random.Generator, n: int, falls: bool) -> list[StepCostInput]:
    # Loads up to 3 body weights and variances up to 10x the reference: beyond anything physical,
    # so the property is checked well past the range the capping has to handle.
    taken = int(rng.integers(0, n)) + 1 if falls else n
    # Per step up to 3 body weights on the crutches for 5 s, 2 kJ of joint work, an advance of
    # -0.1 to 0.3 m (a trunk that slid back included).
    steps = [
        StepCostInput(
            True,
            float(rng.uniform(0, 3 * MASS_KG * GRAVITY_M_S2)),
            float(rng.uniform(0, 10 * PITCH_VARIANCE_REF_DEG2)),
            crutch_impulse_n_s=float(rng.uniform(0, 15 * MASS_KG * GRAVITY_M_S2)),
            positive_work_j=float(rng.uniform(0, 2000.0)),
            advance_m=float(rng.uniform(-0.1, 0.3)),
        )
        for _ in range(taken)
    ]
    if falls:
        steps[-1] = dataclasses.replace(steps[-1], stable=False)
    return steps


@pytest.mark.parametrize("form", ["normalised", "per_metre"])
@pytest.mark.parametrize("n_steps", [1, 6, 10])
def test_every_fall_costs_more_than_every_completed_gait(n_steps: int, form: str) -> None:
    rng = np.random.default_rng(7)
    w = default_weights(form)
    completed = [
        episode_cost(_random_episode(rng, n_steps, False), n_steps, w, form, MASS_KG)
        for _ in range(2000)
    ]
    fallen = [
        episode_cost(_random_episode(rng, n_steps, True), n_steps, w, form, MASS_KG)
        for _ in range(2000)
    ]
    assert min(fallen) > max(completed)


def test_paper_form_lacks_the_property() -> None:
    """Why the normalised form is the default: raw newtons let an early fall look cheap."""
    walk = [StepCostInput(True, 360.0, 3.0)] * 6
    fall = [StepCostInput(False, 0.0, 0.0)]
    assert episode_cost(fall, 6, form="paper") < episode_cost(walk, 6, form="paper")
    fall_cost = episode_cost(fall, 6, EQ7_WEIGHTS, "normalised", MASS_KG)
    assert fall_cost > episode_cost(walk, 6, EQ7_WEIGHTS, "normalised", MASS_KG)


def test_weights_parse() -> None:
    assert CostWeights.parse("1, 0.5,0,0.2") == CostWeights(1.0, 0.5, 0.0, 0.2)
    assert CostWeights.parse("1, 0.5,0") == CostWeights(1.0, 0.5, 0.0, 0.0)  # eq. (7)'s three


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: CostWeights(-1, 1, 1), "w1"),
        (lambda: CostWeights(1, float("nan"), 1), "w2"),
        (lambda: CostWeights(1, 1, 1, -0.5), "w4"),
        (lambda: CostWeights(0, 0, 0, 0), "all be zero"),
        (lambda: CostWeights.parse("1,2"), "four numbers"),
        (lambda: CostWeights.parse("1,2,3,4,5"), "four numbers"),
        (lambda: CostWeights.parse("1,x,2"), "w2"),
        (lambda: episode_cost([], 0), "n_steps"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)] * 3, 2), "more than n_steps"),
        (lambda: episode_cost([StepCostInput(True, -1, 1)], 2, form="paper"), "crutch_load_n"),
        (lambda: episode_cost([StepCostInput(True, 1, np.inf)], 2, form="paper"), "pitch_var"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)], 2), "body_mass_kg"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)], 2, form="raw"), "cost_form"),
        (lambda: episode_cost([StepCostInput(True, 1, 1)], 2, body_mass_kg=75), "impulse"),
        (lambda: episode_cost([], 2, CostWeights(), "paper"), "w4"),
        (lambda: episode_cost([], 2, CostWeights(), "normalised"), "w4"),
    ],
)
def test_bad_input_names_the_argument(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_failed_step_is_graded_by_its_shortfall() -> None:
    def cost(shortfall: float) -> float:
        steps = [StepCostInput(True, 200.0, 2.0), StepCostInput(False, 0.0, 0.0, shortfall)]
        return episode_cost(steps, 6, EQ7_WEIGHTS, "normalised", MASS_KG)

    assert cost(0.0) < cost(0.1) < cost(0.2) < cost(0.3)
    assert cost(0.3) == cost(1.0)  # capped at SHORTFALL_REF_M
    assert cost(0.3) - cost(0.0) == pytest.approx(1.0)  # at most w1 + w2 + w3 more
    # the paper's raw form is eq. (7) as printed: no grading
    raw = [StepCostInput(False, 0.0, 0.0, 0.25)]
    assert episode_cost(raw, 6, form="paper") == pytest.approx(6 / 3)


def test_falls_dominate_whatever_the_shortfall() -> None:
    rng = np.random.default_rng(3)
    for form in ("normalised", "per_metre"):
        w = default_weights(form)
        completed = max(
            episode_cost(_random_episode(rng, 6, False), 6, w, form, MASS_KG) for _ in range(500)
        )
        for _ in range(500):
            steps = _random_episode(rng, 6, True)
            steps[-1] = dataclasses.replace(steps[-1], shortfall_m=0.0)
            assert episode_cost(steps, 6, w, form, MASS_KG) > completed


WEIGHT_N = MASS_KG * GRAVITY_M_S2


def _walk(impulse_n_s: float, work_j: float, advance_m: float, vp: float = 4.0) -> StepCostInput:
    return StepCostInput(True, 200.0, vp, 0.0, impulse_n_s, work_j, advance_m)


def test_per_metre_terms_by_hand() -> None:
    # Two steps: impulses 600 + 400 N s, work 100 + 50 J, advances 0.10 + 0.15 m.
    steps = [_walk(600.0, 100.0, 0.10, 4.0), _walk(400.0, 50.0, 0.15, 16.0)]
    w = CostWeights(1.0, 0.5, 0.2, 0.3)
    crutches = 1000.0 / WEIGHT_N / 0.25 / IMPULSE_REF_BW_S_PER_M
    joints = 150.0 / WEIGHT_N / 0.25 / WORK_REF
    trunk = (4.0 + 16.0) / 2 / PITCH_VARIANCE_REF_DEG2
    c = step_costs(steps, 2, w, "per_metre", MASS_KG)
    assert c.sum() == pytest.approx(0.5 * crutches + 0.3 * joints + 0.2 * trunk, rel=1e-12)
    # each step's share: of the impulse, of the work, and half the trunk term
    first = 0.5 * crutches * 0.6 + 0.3 * joints * 100 / 150 + 0.2 * 4.0 / 2 / 100
    assert c[0] == pytest.approx(first, rel=1e-12)


def test_per_metre_rewards_distance_where_eq7_does_not() -> None:
    """The same steps' crutch impulse, work and sway, walked over twice the distance: half the
    per-metre terms, while eq. (7) (per step) cannot tell them apart."""
    short = [_walk(500.0, 80.0, 0.07)] * 6
    long = [_walk(500.0, 80.0, 0.14)] * 6
    per_metre = [
        episode_cost(s, 6, CostWeights(1, 1, 0, 1), "per_metre", MASS_KG) for s in (short, long)
    ]
    assert per_metre[1] == pytest.approx(per_metre[0] / 2, rel=1e-12)
    eq7 = [episode_cost(s, 6, EQ7_WEIGHTS, "normalised", MASS_KG) for s in (short, long)]
    assert eq7[0] == eq7[1]


def test_per_metre_caps_and_a_trunk_that_did_not_advance() -> None:
    w = CostWeights(1.0, 1.0, 0.0, 1.0)
    standing = [_walk(500.0, 80.0, 0.0), _walk(500.0, 80.0, -0.01)]
    assert episode_cost(standing, 2, w, "per_metre", MASS_KG) == pytest.approx(2.0)
    huge = [_walk(1e7, 1e7, 0.1)]
    assert episode_cost(huge, 1, w, "per_metre", MASS_KG) == pytest.approx(2.0)
