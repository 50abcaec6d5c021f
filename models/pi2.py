"""PI^2 (policy improvement with path integrals) for the gait parameters, Sect. 2.2 and Table 1.

Pure numpy, independent of MuJoCo: the caller runs the rollouts and reports per-step costs.
The parameter vector is theta = [k, t] of eq. (1) in the paper, but everything here works for
any dimension D. The settings and the clinician limits are ``pi2_config.py``; the record of
each update is ``pi2_history.py``.

One update (Table 1, eq. (9)-(13)), with K rollouts of N steps each:

1. Sample theta_k = clip(theta + delta_k, low, high), delta_k ~ N(0, diag(sigma^2)), the
   elements of delta_k independent. The noise used below is the *effective* one,
   theta_k - theta, so a sample pushed back onto a clinician limit only counts for the part of
   its noise that the patient actually walked.
2. The caller walks each theta_k for N steps and returns per-step costs c[k, i] of shape
   (K, N). A step not taken because the episode fell is charged by the caller (eq. (7)
   charges falls by N - m), so the array is always full and always finite.
3. Eq. (9), as settled in the brief: S(k, i) = sum_{j >= i} c[k, j]
   + 0.5 theta_k^T R theta_k, the cost-to-go from step i plus a control cost. The printed
   eq. (9) sums the control cost over all steps and does not depend on i; we use the
   standard per-step PI^2 form instead.
4. Eq. (10): P(k, i) = softmax_k of -(S(k, i) - min_k S) / (lambda (max_k S - min_k S)).
5. Eq. (11): dtheta_i = sum_k P(k, i) delta_k.
6. Eq. (12): dtheta = sum_{i=1}^{N-1} (N - i) dtheta_i / sum_{i=1}^{N-1} (N - i), with the
   paper's 1-indexed i (the last step gets no weight), over the *informative* steps only: a
   step i whose S(k, i) is the same for every rollout is left out of both sums (below). For
   N = 1 the sum is empty and we fall back to dtheta_1. With no informative step, dtheta = 0.
7. Eq. (13): theta <- clip(theta + dtheta, low, high).

Why the min/max normalisation in eq. (10). The printed softmax exp(-S / lambda) depends on the
absolute scale of the costs: with crutch loads of hundreds of newtons every weight but one
underflows to 0 (a greedy pick of the single best rollout); with costs near 0 the weights are
all ~1/K and nothing is learned. Subtracting min_k S and dividing by the range makes P
invariant to adding a constant to, or rescaling, the costs, so lambda means the same thing on
every slope and for every patient: the best rollout has exponent 0 and the worst -1/lambda.
It also keeps exp() in [exp(-1/lambda), 1], so it can never overflow. When all rollouts cost
the same (max == min, e.g. every rollout fell at the same step and is charged alike), there is
no information, and P is uniform instead of 0/0 = NaN.

Why uninformative steps are left out of eq. (12). A step whose cost-to-go is the same for
every rollout (typically: every rollout fell at an earlier step, so each later step carries
the same fall charge) has a uniform P, and its dtheta_i is the plain mean of the K noise
vectors: a random move that says nothing about the costs. Eq. (12) as printed would add it
with the step's full weight. When every rollout falls in step 0 of N = 6, steps 1-5 hold
10 of eq. (12)'s 15 weight units, so two thirds of each update was a random walk and the one
informative third (which rollout failed least badly) was diluted by the same amount; from
the Table 2 start [1.23, -0.2], where every nearby gait steps backwards, PI^2 then found a
stable gait within 20 updates for 2 of seeds 0-5, and with the uninformative steps left out
for all 6 (README, "Learning jobs"). Where every step is informative, nothing changes.

The weights (N - i). theta is constant over an episode, so every dtheta_i is a
probability-weighted mean of the same K noise vectors delta_k; only the weights P(k, i)
differ, because S(k, i) only counts the costs from step i on. Eq. (12) is therefore a
weighted mean of the delta_k with weights sum_i (N - i) P(k, i) / sum_i (N - i): early
steps, whose cost-to-go covers more of the episode, count more (the brief's remark).

Determinism. All randomness comes from one ``numpy.random.Generator(PCG64(seed))``. The same
seed gives the same history bit for bit, and :meth:`PI2.state_dict` holds the generator
state, so a run resumed from a checkpoint continues exactly as an uninterrupted run would.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exogait.models.checks import finite, finite_array, integer_at_least
from exogait.models.pi2_config import (  # DEFAULT_*: re-exported (sessions, web, server)
    DEFAULT_KT_HIGH,
    DEFAULT_KT_LOW,
    DEFAULT_KT_SIGMA,
    DEFAULT_LAMBDA,
    PI2Config,
)
from exogait.models.pi2_history import PI2Result, PI2Update, frozen

STATE_VERSION: int = 1
"""Version of the :meth:`PI2.state_dict` layout; bumped whenever it changes incompatibly."""


def path_costs(costs: np.ndarray, samples: np.ndarray, control_cost: np.ndarray) -> np.ndarray:
    """Eq. (9) as settled: S(k, i) = sum_{j >= i} c[k, j] + 0.5 theta_k^T R theta_k, (K, N)."""
    cost_to_go = np.cumsum(costs[:, ::-1], axis=1)[:, ::-1]
    control = 0.5 * np.einsum("kd,de,ke->k", samples, control_cost, samples)
    return cost_to_go + control[:, None]


def informative_steps(S: np.ndarray) -> np.ndarray:
    """Steps i (columns of S, (K, N)) whose path costs differ between rollouts, (N,) bool.

    A range at rounding level carries no information about the rollouts; amplifying it to
    the full [0, 1/lambda] of eq. (10) would turn float noise into a confident choice.
    """
    span = S.max(axis=0) - S.min(axis=0)
    return span > 4.0 * np.finfo(float).eps * np.abs(S).max(axis=0)


def probabilities(S: np.ndarray, lam: float) -> np.ndarray:
    """Eq. (10) with min/max normalisation per step i; a column with max == min is uniform."""
    n_rollouts = S.shape[0]
    lo = S.min(axis=0)
    span = S.max(axis=0) - lo
    informative = informative_steps(S)
    safe_span = np.where(informative, span, 1.0)
    logits = -(S - lo) / (lam * safe_span)
    weights = np.exp(logits)  # in [exp(-1/lam), 1]: the best rollout has weight 1, no overflow
    P = weights / weights.sum(axis=0)
    P[:, ~informative] = 1.0 / n_rollouts
    return P


def step_weights(n_steps: int) -> np.ndarray:
    """Weights of eq. (12) on dtheta_i, 0-indexed: (N - i) for the paper's i = 1..N-1 and 0 for
    the last step; [1] for N = 1, where the printed sum would be empty."""
    if n_steps == 1:
        return np.ones(1)
    w = np.arange(n_steps, 0, -1, dtype=float) - 1.0  # N-1, ..., 1, 0
    return w / w.sum()


class PI2:
    """Ask/tell PI^2, for rollouts run elsewhere (e.g. in parallel worker processes).

    ``ask()`` returns the K samples of the next update; calling it again before ``tell`` returns
    the same samples. ``tell(costs)`` takes the (K, N) per-step costs of those samples in the same
    order and applies eq. (9)-(13). ``state_dict()`` / ``from_state_dict()`` checkpoint and
    resume exactly, also between ``ask`` and ``tell``.
    """

    def __init__(self, config: PI2Config, theta0: ArrayLike) -> None:
        if not isinstance(config, PI2Config):
            raise ValueError(f"config must be a PI2Config, got {type(config).__name__}")
        self._config = config
        self._low = np.asarray(config.low, dtype=float)
        self._high = np.asarray(config.high, dtype=float)
        self._R = np.asarray(config.control_cost, dtype=float)
        theta = finite_array("theta0", theta0, ndim=1)
        if theta.shape != (config.dim,):
            raise ValueError(f"theta0 must have length {config.dim}, got {theta.shape[0]}")
        if np.any(theta < self._low) or np.any(theta > self._high):
            raise ValueError(
                f"theta0 must lie within [low, high] = [{list(config.low)}, {list(config.high)}],"
                f" got {theta.tolist()}"
            )
        self._theta = theta.copy()
        self._sigma = np.asarray(config.sigma, dtype=float).copy()
        self._rng = np.random.Generator(np.random.PCG64(config.seed))
        self._pending: np.ndarray | None = None
        self._history: list[PI2Update] = []

    @property
    def config(self) -> PI2Config:
        return self._config

    @property
    def theta(self) -> np.ndarray:
        """Current mean, (D,) (a copy)."""
        return self._theta.copy()

    @property
    def sigma(self) -> np.ndarray:
        """Exploration for the next samples, (D,) (a copy)."""
        return self._sigma.copy()

    @property
    def history(self) -> list[PI2Update]:
        """All updates so far, oldest first (a new list; the updates are immutable)."""
        return list(self._history)

    def ask(self) -> np.ndarray:
        """Samples theta_k for the next update, (K, D), within [low, high] (Table 1, step 1)."""
        if self._pending is None:
            cfg = self._config
            noise = self._rng.standard_normal((cfg.n_rollouts, cfg.dim)) * self._sigma
            self._pending = frozen(np.clip(self._theta + noise, self._low, self._high))
        return self._pending.copy()

    def tell(self, costs: ArrayLike, decay: bool = True) -> PI2Update:
        """Apply eq. (9)-(13) to the per-step costs c[k, i] of the samples from :meth:`ask`.

        ``decay``: whether sigma decays after this update (``sigma_decay``); a caller whose
        rollouts taught it nothing it can use yet may keep exploring as widely.

        ``costs`` must be finite with shape (K, N). Infinite costs are rejected rather than
        treated as "infinitely bad": one +inf makes the min/max range infinite and every other
        rollout indistinguishable. Charge a fall with a finite cost per step not taken.
        """
        if self._pending is None:
            raise RuntimeError("tell() needs the samples of a preceding ask()")
        cfg = self._config
        c = finite_array("costs", costs, ndim=2)
        if c.shape != (cfg.n_rollouts, cfg.n_steps):
            raise ValueError(
                f"costs must have shape ({cfg.n_rollouts}, {cfg.n_steps}) (K, N), got {c.shape}"
            )
        samples = self._pending
        theta = self._theta
        deltas = samples - theta
        S = path_costs(c, samples, self._R)
        P = probabilities(S, cfg.lam)
        dtheta_i = P.T @ deltas  # eq. (11), (N, D)
        weights = step_weights(cfg.n_steps) * informative_steps(S)
        total = weights.sum()
        # Eq. (12) over the informative steps (module docstring); none: no information, no move.
        dtheta = (weights / total) @ dtheta_i if total > 0.0 else np.zeros_like(theta)
        # theta + dtheta is a convex combination of the samples, so it is already within the
        # limits up to rounding; the clip of eq. (13) only guards that rounding.
        theta_new = np.clip(theta + dtheta, self._low, self._high)
        update = PI2Update(
            index=len(self._history),
            theta=frozen(theta),
            samples=samples,
            costs=frozen(c),
            S=frozen(S),
            P=frozen(P),
            dtheta=frozen(dtheta),
            theta_new=frozen(theta_new),
            sigma=frozen(self._sigma),
        )
        self._history.append(update)
        self._theta = theta_new.copy()
        if decay:
            self._sigma = self._sigma * cfg.sigma_decay
        self._pending = None
        return update

    def record_evaluation(self, cost: float) -> PI2Update:
        """Attach the cost of the evaluation run with the new theta (Table 1's last two lines)
        to the latest update and return the amended update."""
        if not self._history:
            raise RuntimeError("record_evaluation() needs a preceding tell()")
        update = replace(self._history[-1], evaluation_cost=finite("cost", cost))
        self._history[-1] = update
        return update

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly; JSON-serialisable (lists, floats, ints)."""
        return {
            "version": STATE_VERSION,
            "config": self._config.to_dict(),
            "theta": self._theta.tolist(),
            "sigma": self._sigma.tolist(),
            "rng": _jsonable(self._rng.bit_generator.state),
            "pending": None if self._pending is None else self._pending.tolist(),
            "history": [u.to_dict() for u in self._history],
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> PI2:
        """Rebuild a :class:`PI2` from :meth:`state_dict` (also after a JSON round trip)."""
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise ValueError(f"state must be a PI2 state_dict of version {STATE_VERSION}")
        try:
            config = PI2Config(**state["config"])
            # theta0 is only used for validation here; the real theta is set below.
            opt = cls(config, state["theta"])
            opt._sigma = finite_array("state sigma", state["sigma"], ndim=1).copy()
            opt._rng.bit_generator.state = state["rng"]
            pending = state["pending"]
            opt._pending = (
                None if pending is None else frozen(finite_array("state pending", pending, ndim=2))
            )
            opt._history = [PI2Update.from_dict(u) for u in state["history"]]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"state is not a valid PI2 state_dict: {exc!r}") from None
        if opt._sigma.shape != (config.dim,):
            raise ValueError(f"state sigma must have length {config.dim}")
        if opt._pending is not None and opt._pending.shape != (config.n_rollouts, config.dim):
            raise ValueError(f"state pending must have shape ({config.n_rollouts}, {config.dim})")
        return opt


def _jsonable(obj: Any) -> Any:
    """numpy's bit_generator.state is plain dicts and Python ints; make sure of it."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def minimize(
    step_costs: Callable[[np.ndarray], ArrayLike],
    theta0: ArrayLike,
    config: PI2Config,
    n_updates: int,
    evaluate: Callable[[np.ndarray], float] | None = None,
) -> PI2Result:
    """Run ``n_updates`` PI^2 updates serially (Table 1).

    step_costs(theta_k) returns the N per-step costs of one rollout with theta_k.
    evaluate(theta), if given, is called after each update with the new theta (the paper's
    evaluation experiment) and its cost is stored with the update.
    """
    n_updates = integer_at_least("n_updates", n_updates, 0)
    opt = PI2(config, theta0)
    evaluation_costs: list[float] = []
    for _ in range(n_updates):
        samples = opt.ask()
        rows = [finite_array("step_costs(theta)", step_costs(s), ndim=1) for s in samples]
        if any(r.shape != (config.n_steps,) for r in rows):
            raise ValueError(f"step_costs(theta) must return {config.n_steps} per-step costs")
        opt.tell(np.stack(rows))
        if evaluate is not None:
            cost = finite("evaluate(theta)", evaluate(opt.theta))
            opt.record_evaluation(cost)
            evaluation_costs.append(cost)
    return PI2Result(theta=opt.theta, history=opt.history, evaluation_costs=evaluation_costs)


__all__: Sequence[str] = (
    "DEFAULT_KT_HIGH",
    "DEFAULT_KT_LOW",
    "DEFAULT_KT_SIGMA",
    "DEFAULT_LAMBDA",
    "PI2",
    "PI2Config",
    "PI2Result",
    "PI2Update",
    "informative_steps",
    "minimize",
    "path_costs",
    "probabilities",
    "step_weights",
)
