"""PI^2 of Sect. 2.2, Table 1 and eq. (9)-(13): convergence, the weights, determinism, resume."""

import json
import math

import numpy as np
import pytest

from exogait.models.pi2 import (
    PI2,
    informative_steps,
    minimize,
    path_costs,
    probabilities,
    step_weights,
)
from exogait.models.pi2_config import DEFAULT_KT_HIGH, DEFAULT_KT_LOW, PI2Config, default_kt_config

# --- the synthetic problem ------------------------------------------------------------------
# Per-step quadratic costs c_i(theta) = a_i ||A (theta - theta*)||^2 + b_i with the paper's
# optimum theta* = [1.53, 0.13]. A works in units of the clinician ranges (k in [0.5, 3], a
# range of 2.5; t in [-0.4, 0.5], a range of 0.9), so k and t are scaled like the real problem.
# Its first row is a "step length" term in which k and t both lengthen the step, as in eq. (1);
# its second row is a separating term at half that weight, standing in for what separates k and
# t in the real problem (Z_com varying between steps, the eq. (9) control cost). The real
# problem is far closer to degenerate (k/Z_com with Z_com ~ 90 cm); that is a property of the
# gait cost, not of PI^2, and is shown by the cost landscape, not here. a_i grows along the
# episode and b_i is a per-step offset the same for every rollout (the min/max normalisation
# must cancel it).
THETA_STAR = np.array([1.53, 0.13])
RANGE = np.array(DEFAULT_KT_HIGH) - np.array(DEFAULT_KT_LOW)
A = np.array([[1.0, 1.0], [0.5, -0.5]]) / RANGE
N_STEPS = 6
A_I = 1.0 + 0.2 * np.arange(N_STEPS)
B_I = 0.05 * np.arange(N_STEPS)
TABLE2_STARTS = [(2.0, 0.1), (1.74, 0.0), (1.23, -0.2), (1.0, 0.3)]
TOLERANCE = 0.02  # per coordinate, |k - k*| and |t - t*| each: stricter than the norm
N_UPDATES = 20  # the paper's "within 20 iterations"


def synthetic_step_costs(theta: np.ndarray) -> np.ndarray:
    e = A @ (np.asarray(theta) - THETA_STAR)
    return A_I * float(e @ e) + B_I


def synthetic_total_cost(theta: np.ndarray) -> float:
    return float(synthetic_step_costs(theta).sum())


def run(opt: PI2, n_updates: int) -> None:
    for _ in range(n_updates):
        opt.tell(np.stack([synthetic_step_costs(s) for s in opt.ask()]))


def history_as_lists(opt: PI2) -> list[dict]:
    # Python floats compare exactly, so equal lists mean equal bit for bit.
    return [u.to_dict() for u in opt.history]


# --- convergence ----------------------------------------------------------------------------


@pytest.mark.parametrize("start", TABLE2_STARTS)
def test_converges_from_every_table2_start(start: tuple[float, float]) -> None:
    # One documented configuration for all four starts: default_kt_config(), K = 5, N = 6.
    result = minimize(
        synthetic_step_costs,
        start,
        default_kt_config(seed=0),
        N_UPDATES,
        evaluate=synthetic_total_cost,
    )
    assert len(result.history) == N_UPDATES
    error = np.abs(result.theta - THETA_STAR)
    assert np.all(error < TOLERANCE), f"from {start}: theta {result.theta}, error {error}"
    # The evaluation cost (Table 1's last line) lost over 99 % of its excess over the optimum.
    best = synthetic_total_cost(THETA_STAR)
    excess_start = synthetic_total_cost(np.array(start)) - best
    assert result.evaluation_costs[-1] - best < 0.01 * excess_start


def test_convergence_is_not_luck_of_one_seed() -> None:
    # Over 25 seeds x 4 starts: measured 3 of 200 runs outside 0.02 over 50 seeds (the slowest
    # start, [1.23, -0.2], runs out of exploration along the valley), so demand 95 %.
    errors = []
    for seed in range(25):
        for start in TABLE2_STARTS:
            result = minimize(synthetic_step_costs, start, default_kt_config(seed=seed), N_UPDATES)
            errors.append(float(np.abs(result.theta - THETA_STAR).max()))
    errors_arr = np.array(errors)
    assert np.mean(errors_arr < TOLERANCE) >= 0.95
    assert np.median(errors_arr) < 0.01
    assert errors_arr.max() < 0.1


# --- eq. (9)-(12) by hand -------------------------------------------------------------------


def test_path_costs_are_cost_to_go_plus_control_cost() -> None:
    costs = np.array([[1.0, 2.0, 3.0], [0.5, 0.0, 4.0]])
    samples = np.array([[1.0, 2.0], [3.0, -1.0]])
    R = np.array([[2.0, 0.0], [0.0, 4.0]])
    S = path_costs(costs, samples, R)
    control = 0.5 * np.array([2 * 1 + 4 * 4, 2 * 9 + 4 * 1])  # 9, 11
    expected = np.array([[6.0, 5.0, 3.0], [4.5, 4.0, 4.0]]) + control[:, None]
    np.testing.assert_allclose(S, expected)


def test_probabilities_follow_eq10_with_min_max_normalisation() -> None:
    S = np.array([[0.0], [5.0], [10.0]])
    P = probabilities(S, lam=0.5)
    expected = np.exp(-np.array([0.0, 0.5, 1.0]) / 0.5)
    np.testing.assert_allclose(P[:, 0], expected / expected.sum())
    # Invariant to the cost scale (a power of two, so bit for bit) and, up to rounding, to a
    # shift: the printed exp(-S/lambda) would be neither.
    np.testing.assert_array_equal(probabilities(1024.0 * S, 0.5), P)
    np.testing.assert_allclose(probabilities(S + 660.0, 0.5), P, rtol=1e-12)


@pytest.mark.filterwarnings("error")  # a 0/0 on the way counts as a NaN
def test_equal_costs_give_uniform_weights_and_no_nan() -> None:
    cfg = default_kt_config(seed=3)
    opt = PI2(cfg, (1.5, 0.1))
    samples = opt.ask()
    update = opt.tell(np.full((cfg.n_rollouts, cfg.n_steps), 7.25))
    np.testing.assert_array_equal(update.P, np.full(update.P.shape, 1.0 / cfg.n_rollouts))
    # No information, no move (not the mean of the noise: a random walk).
    assert np.any(samples != update.theta)
    np.testing.assert_array_equal(update.dtheta, 0.0)
    np.testing.assert_array_equal(update.theta_new, update.theta)
    # Only step 0 differs between rollouts (all fell in it, some worse): the later columns
    # carry no information, so eq. (12) is that step's eq. (11) alone.
    costs = np.full((cfg.n_rollouts, cfg.n_steps), 1.0)
    costs[:, 0] = np.arange(cfg.n_rollouts)
    samples = opt.ask()
    update = opt.tell(costs)
    np.testing.assert_array_equal(update.P[:, 1:], 1.0 / cfg.n_rollouts)
    assert update.P[0, 0] > update.P[-1, 0]
    np.testing.assert_allclose(update.P.sum(axis=0), 1.0)
    np.testing.assert_allclose(update.dtheta, update.P[:, 0] @ (samples - update.theta))


def test_uninformative_steps_are_left_out_of_eq12() -> None:
    S = np.array([[3.0, 1.0, 2.0], [4.0, 1.0, np.nextafter(2.0, 3.0)]])
    np.testing.assert_array_equal(informative_steps(S), [True, False, False])
    # Steps 0 and 2 informative, step 1 not: eq. (12)'s weights 3 and 1 (N = 4) renormalised.
    cfg = PI2Config(n_rollouts=2, n_steps=4, lam=1.0, sigma=(0.1,), low=(-1.0,), high=(1.0,))
    opt = PI2(cfg, (0.0,))
    delta = opt.ask()[:, 0]
    # S = [[2, 2, 1, 1], [3, 2, 2, 1]]
    update = opt.tell(np.array([[0.0, 1.0, 0.0, 1.0], [1.0, 0.0, 1.0, 1.0]]))
    np.testing.assert_array_equal(informative_steps(update.S), [True, False, True, False])
    dtheta_i = update.P.T @ delta
    np.testing.assert_allclose(update.dtheta, [(3 * dtheta_i[0] + 1 * dtheta_i[2]) / 4])


@pytest.mark.filterwarnings("error")  # a 0/0 on the way counts as a NaN
def test_all_zero_costs_are_uniform() -> None:
    P = probabilities(np.zeros((4, 3)), lam=0.1)
    np.testing.assert_array_equal(P, 0.25)


@pytest.mark.filterwarnings("error")  # a 0/0 on the way counts as a NaN
def test_rounding_level_differences_are_not_amplified() -> None:
    # Costs that differ by one ulp (e.g. summed in another order) carry no information; the
    # min/max normalisation must not stretch them into a confident e^10 : 1 choice.
    S = np.array([[660.0], [np.nextafter(660.0, 1e9)], [660.0]])
    np.testing.assert_array_equal(probabilities(S, 0.1), 1.0 / 3.0)


def test_step_weights_are_eq12() -> None:
    np.testing.assert_allclose(step_weights(6), np.array([5, 4, 3, 2, 1, 0]) / 15)
    np.testing.assert_array_equal(step_weights(1), [1.0])
    np.testing.assert_allclose(step_weights(2), [1.0, 0.0])


def test_one_update_by_hand() -> None:
    cfg = PI2Config(n_rollouts=2, n_steps=3, lam=1.0, sigma=(0.1,), low=(-1.0,), high=(1.0,))
    opt = PI2(cfg, (0.0,))
    samples = opt.ask()
    delta = samples[:, 0]
    costs = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 5.0]])
    update = opt.tell(costs)
    # S = [[3, 2, 1], [5, 5, 5]]: rollout 0 is best at i = 0 and 1, the tie-free column 2 too.
    w_best = 1.0 / (1.0 + math.exp(-1.0))
    P_expected = np.array([[w_best, w_best, w_best], [1 - w_best, 1 - w_best, 1 - w_best]])
    np.testing.assert_allclose(update.P, P_expected)
    dtheta_i = P_expected.T @ delta  # eq. (11)
    expected = (2 * dtheta_i[0] + 1 * dtheta_i[1]) / 3  # eq. (12), N = 3: weights 2, 1, 0
    np.testing.assert_allclose(update.dtheta, [expected])
    np.testing.assert_allclose(update.theta_new, [expected])


def test_single_step_episodes_work() -> None:
    cfg = default_kt_config(n_steps=1, seed=1)
    result = minimize(lambda th: synthetic_step_costs(th)[:1], (1.0, 0.3), cfg, 3)
    assert len(result.history) == 3
    assert np.all(np.isfinite(result.theta))
    assert np.any(result.theta != (1.0, 0.3))


def test_control_cost_pulls_towards_the_origin() -> None:
    # With no task cost at all, only 0.5 theta^T R theta ranks the rollouts.
    cfg = default_kt_config(control_cost=np.eye(2), seed=2)
    result = minimize(lambda th: np.zeros(6), (2.0, 0.3), cfg, 10)
    assert result.theta[0] < 1.5 and abs(result.theta[1]) < 0.3


def test_sigma_decays_per_update() -> None:
    cfg = default_kt_config(sigma=(0.2, 0.1), sigma_decay=0.5)
    opt = PI2(cfg, (1.5, 0.1))
    run(opt, 3)
    for j, update in enumerate(opt.history):
        np.testing.assert_allclose(update.sigma, np.array([0.2, 0.1]) * 0.5**j)
    np.testing.assert_allclose(opt.sigma, np.array([0.2, 0.1]) * 0.125)


def test_sigma_holds_when_the_caller_says_so() -> None:
    opt = PI2(default_kt_config(sigma=(0.2, 0.1), sigma_decay=0.5), (1.5, 0.1))
    samples = opt.ask()
    opt.tell(np.ones((len(samples), 6)) + samples[:, :1], decay=False)
    np.testing.assert_allclose(opt.sigma, [0.2, 0.1])
    samples = opt.ask()
    opt.tell(np.ones((len(samples), 6)) + samples[:, :1])
    np.testing.assert_allclose(opt.sigma, [0.1, 0.05])


# --- determinism and resume -----------------------------------------------------------------


def test_same_seed_same_history_other_seed_different() -> None:
    runs = []
    for seed in (5, 5, 6):
        opt = PI2(default_kt_config(seed=seed), (1.0, 0.3))
        run(opt, 8)
        runs.append(history_as_lists(opt))
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_ask_twice_gives_the_same_samples() -> None:
    opt = PI2(default_kt_config(seed=4), (1.5, 0.1))
    first = opt.ask()
    first[:] = 0.0  # the caller's copy; must not leak into the optimiser
    np.testing.assert_array_equal(opt.ask(), opt.ask())
    assert np.all(opt.ask() != 0.0)


def test_tell_without_ask_is_refused() -> None:
    opt = PI2(default_kt_config(), (1.5, 0.1))
    with pytest.raises(RuntimeError, match="ask"):
        opt.tell(np.zeros((5, 6)))


@pytest.mark.parametrize("json_round_trip", [False, True])
def test_resume_from_state_dict_equals_uninterrupted_run(json_round_trip: bool) -> None:
    cfg = default_kt_config(seed=11)
    whole = PI2(cfg, (1.23, -0.2))
    run(whole, 12)

    first = PI2(cfg, (1.23, -0.2))
    run(first, 5)
    state = first.state_dict()
    if json_round_trip:
        state = json.loads(json.dumps(state))
    resumed = PI2.from_state_dict(state)
    run(resumed, 7)
    assert history_as_lists(resumed) == history_as_lists(whole)
    np.testing.assert_array_equal(resumed.theta, whole.theta)
    np.testing.assert_array_equal(resumed.sigma, whole.sigma)


def test_resume_between_ask_and_tell() -> None:
    cfg = default_kt_config(seed=12)
    whole = PI2(cfg, (2.0, 0.1))
    run(whole, 4)

    part = PI2(cfg, (2.0, 0.1))
    run(part, 2)
    asked = part.ask()
    resumed = PI2.from_state_dict(json.loads(json.dumps(part.state_dict())))
    np.testing.assert_array_equal(resumed.ask(), asked)
    run(resumed, 2)
    assert history_as_lists(resumed) == history_as_lists(whole)


def test_evaluation_costs_survive_resume() -> None:
    cfg = default_kt_config(seed=13)
    opt = PI2(cfg, (1.0, 0.3))
    run(opt, 1)
    opt.record_evaluation(synthetic_total_cost(opt.theta))
    resumed = PI2.from_state_dict(json.loads(json.dumps(opt.state_dict())))
    assert resumed.history[0].evaluation_cost == synthetic_total_cost(opt.theta)


def test_malformed_state_is_refused() -> None:
    with pytest.raises(ValueError, match="state"):
        PI2.from_state_dict({"version": 999})
    state = PI2(default_kt_config(), (1.5, 0.1)).state_dict()
    del state["rng"]
    with pytest.raises(ValueError, match="state"):
        PI2.from_state_dict(state)


# --- bounds ---------------------------------------------------------------------------------


def test_bounds_hold_for_every_sample_and_theta() -> None:
    # Start on a corner with exploration wider than the range, so clipping really happens.
    cfg = default_kt_config(sigma=(3.0, 1.0), sigma_decay=1.0, seed=7)
    low, high = np.array(cfg.low), np.array(cfg.high)
    opt = PI2(cfg, (3.0, -0.4))
    clipped = 0
    for _ in range(10):
        samples = opt.ask()
        assert np.all(samples >= low) and np.all(samples <= high)
        clipped += int(np.sum((samples == low) | (samples == high)))
        update = opt.tell(np.stack([synthetic_step_costs(s) for s in samples]))
        # The step is built from the effective, clipped noise theta_k - theta (eq. (11)-(12)).
        effective = samples - update.theta
        np.testing.assert_allclose(update.deltas, effective)
        expected = step_weights(cfg.n_steps) @ (update.P.T @ effective)
        np.testing.assert_allclose(update.dtheta, expected, rtol=1e-12, atol=1e-15)
        assert np.all(update.theta_new >= low) and np.all(update.theta_new <= high)
    assert clipped > 0


# --- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "theta0",
    [(math.nan, 0.1), (1.5, math.inf), (0.4, 0.1), (1.5, 0.6), (1.5,), (1.5, 0.1, 0.0)],
)
def test_bad_theta0_names_the_argument(theta0: tuple) -> None:
    with pytest.raises(ValueError, match="theta0"):
        PI2(default_kt_config(), theta0)


@pytest.mark.parametrize(
    "costs",
    [
        np.full((5, 6), math.nan),
        np.where(np.eye(5, 6) > 0, math.inf, 1.0),
        np.zeros((4, 6)),
        np.zeros((5, 5)),
        np.zeros(30),
    ],
)
def test_bad_costs_name_the_argument(costs: np.ndarray) -> None:
    opt = PI2(default_kt_config(), (1.5, 0.1))
    opt.ask()
    with pytest.raises(ValueError, match="costs"):
        opt.tell(costs)
    # A refused tell leaves the optimiser as it was.
    assert opt.history == []
