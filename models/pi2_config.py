"""The settings of a PI^2 run (Table 1's K, N, lambda, sigma, R) and the clinician limits.

theta = [k, t] of eq. (1) has its documented defaults here (``default_kt_config``); the config
itself works for any dimension D. The update rule that uses it is ``pi2.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exogait.models.checks import finite, finite_array, integer_at_least, positive

DEFAULT_LAMBDA: float = 0.1
"""Temperature of eq. (10) on min/max-normalised costs: the best rollout has exponent 0 and
the worst -1/lambda = -10, i.e. a weight ratio of e^10. This is h = 10 of the PI^2/PI^BB
literature (Theodorou et al. 2010; Stulp and Sigaud 2012): close enough to greedy to make real
progress with only K = 5 rollouts, soft enough that the second and third best rollouts still
average out part of the noise."""

DEFAULT_KT_LOW: tuple[float, float] = (0.5, -0.4)
"""Default clinician limits for theta = [k, t], low side. They contain every Table 2 start
(k in [1, 2], t in [-0.2, 0.3]) with a margin; with Z_com of about 90 cm the extremes give
step lengths from about -0.39 m to +0.53 m, beyond anything a clinician would allow."""

DEFAULT_KT_HIGH: tuple[float, float] = (3.0, 0.5)
"""Default clinician limits for theta = [k, t], high side (see ``DEFAULT_KT_LOW``)."""

DEFAULT_KT_SIGMA: tuple[float, float] = (0.25, 0.09)
"""Default exploration for [k, t]: one tenth of the range of each limit, so both parameters
are explored alike relative to what the clinician allows."""

DEFAULT_KT_SIGMA_DECAY: float = 0.85
"""Default per-update decay of the exploration for [k, t]: after 20 updates (the paper's
budget) sigma is 0.85^20 = 4 % of its start, about 0.01 in k and 0.003 in t, which bounds the
jitter of the final estimate, while the sum of sigma over the updates (6.4 sigma_0, about
1.6 in k and 0.6 in t) still lets theta travel across the whole Table 2 range. (A learning
job skips the decay after updates in which no gait completed a step: ``learning.py``.)"""


def _as_tuple(name: str, value: ArrayLike) -> tuple[float, ...]:
    return tuple(float(x) for x in finite_array(name, value, ndim=1))


@dataclass(frozen=True, kw_only=True)
class PI2Config:
    """Settings of a PI^2 run. Arrays are stored as tuples so the config is hashable.

    n_rollouts: K, rollouts per update (>= 2: the softmax of eq. (10) needs a comparison).
    n_steps: N, steps per rollout (>= 1).
    lam: temperature lambda > 0 of eq. (10) on min/max-normalised costs
        (default ``DEFAULT_LAMBDA`` = 0.1). Smaller is greedier.
    sigma: per-dimension exploration standard deviation (>= 0; 0 freezes that parameter).
    sigma_decay: sigma is multiplied by this after every update, in (0, 1]; 1 keeps it fixed.
    control_cost: R of eq. (9), D x D, positive semi-definite. None means zeros: theta = [k, t]
        is not a control effort around zero, so 0.5 theta^T R theta pulls the gait towards
        k = t = 0 (a zero step), which is not a clinical preference. A small diagonal R can be
        set on purpose to break the near-degeneracy of k and t (the brief), knowing it biases
        the optimum towards the origin.
    low, high: clinician limits per dimension, low <= high (equal freezes the parameter).
    seed: seed of the numpy PCG64 generator (>= 0).
    """

    n_rollouts: int = 5
    n_steps: int = 6
    lam: float = DEFAULT_LAMBDA
    sigma: tuple[float, ...] | np.ndarray
    sigma_decay: float = 1.0
    control_cost: tuple[tuple[float, ...], ...] | np.ndarray | None = None
    low: tuple[float, ...] | np.ndarray
    high: tuple[float, ...] | np.ndarray
    seed: int = 0

    def __post_init__(self) -> None:
        integer_at_least("n_rollouts", self.n_rollouts, 2)
        integer_at_least("n_steps", self.n_steps, 1)
        integer_at_least("seed", self.seed, 0)
        positive("lam", self.lam)
        decay = finite("sigma_decay", self.sigma_decay)
        if not 0.0 < decay <= 1.0:
            raise ValueError(f"sigma_decay must be in (0, 1], got {decay}")
        sigma = _as_tuple("sigma", self.sigma)
        if min(sigma) < 0.0:
            raise ValueError(f"sigma must be >= 0, got {sigma}")
        dim = len(sigma)
        low = _as_tuple("low", self.low)
        high = _as_tuple("high", self.high)
        if len(low) != dim:
            raise ValueError(f"low must have length {dim} (as sigma), got {len(low)}")
        if len(high) != dim:
            raise ValueError(f"high must have length {dim} (as sigma), got {len(high)}")
        if any(lo > hi for lo, hi in zip(low, high, strict=True)):
            raise ValueError(f"low must be <= high elementwise, got low={low}, high={high}")
        if self.control_cost is None:
            r = np.zeros((dim, dim))
        else:
            r = finite_array("control_cost", self.control_cost, ndim=2)
            if r.shape != (dim, dim):
                raise ValueError(f"control_cost must have shape ({dim}, {dim}), got {r.shape}")
            # Only the symmetric part enters theta^T R theta; a negative eigenvalue would
            # reward ever larger parameters and push every sample onto a limit.
            eig_min = float(np.linalg.eigvalsh(0.5 * (r + r.T)).min())
            if eig_min < -1e-12 * max(1.0, float(np.abs(r).max())):
                raise ValueError(f"control_cost must be positive semi-definite, got {r.tolist()}")
        object.__setattr__(self, "n_rollouts", int(self.n_rollouts))
        object.__setattr__(self, "n_steps", int(self.n_steps))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "lam", float(self.lam))
        object.__setattr__(self, "sigma_decay", decay)
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "control_cost", tuple(tuple(float(x) for x in row) for row in r))

    @property
    def dim(self) -> int:
        """D, the number of parameters."""
        return len(self.sigma)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict; ``PI2Config(**d)`` rebuilds an equal config."""
        return {
            "n_rollouts": self.n_rollouts,
            "n_steps": self.n_steps,
            "lam": self.lam,
            "sigma": list(self.sigma),
            "sigma_decay": self.sigma_decay,
            "control_cost": [list(row) for row in self.control_cost],
            "low": list(self.low),
            "high": list(self.high),
            "seed": self.seed,
        }


def default_kt_config(**overrides: Any) -> PI2Config:
    """The documented default config for theta = [k, t]: K = 5, N = 6 as in the paper,
    lambda = ``DEFAULT_LAMBDA``, sigma = ``DEFAULT_KT_SIGMA`` decaying by
    ``DEFAULT_KT_SIGMA_DECAY``, R = 0, limits ``DEFAULT_KT_LOW``/``DEFAULT_KT_HIGH``.
    Any field can be overridden by keyword."""
    kwargs: dict[str, Any] = {
        "n_rollouts": 5,
        "n_steps": 6,
        "lam": DEFAULT_LAMBDA,
        "sigma": DEFAULT_KT_SIGMA,
        "sigma_decay": DEFAULT_KT_SIGMA_DECAY,
        "control_cost": None,
        "low": DEFAULT_KT_LOW,
        "high": DEFAULT_KT_HIGH,
        "seed": 0,
    }
    kwargs.update(overrides)
    return PI2Config(**kwargs)
