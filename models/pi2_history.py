"""The record of a PI^2 run: what each update of Table 1 saw and did, and a serial run's result.

Read-only and JSON round-trippable (Python floats round-trip exactly through JSON), so a
history stored with a learning job is the history that was computed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


def frozen(arr: np.ndarray) -> np.ndarray:
    """A read-only float copy of ``arr``."""
    out = np.array(arr, dtype=float, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class PI2Update:
    """Everything one update saw and did. Arrays are read-only.

    index: 0-based number of the update.
    theta: mean before the update, (D,).
    samples: theta_k = clip(theta + delta_k, low, high), (K, D).
    costs: per-step costs c[k, i] reported by the caller, (K, N).
    S: path costs of eq. (9), (K, N).
    P: probabilities of eq. (10), (K, N); each column sums to 1.
    dtheta: the step of eq. (12), (D,).
    theta_new: mean after eq. (13), (D,).
    sigma: exploration used for these samples, (D,).
    evaluation_cost: cost of the evaluation run with theta_new (Table 1's last line), if any.
    """

    index: int
    theta: np.ndarray
    samples: np.ndarray
    costs: np.ndarray
    S: np.ndarray
    P: np.ndarray
    dtheta: np.ndarray
    theta_new: np.ndarray
    sigma: np.ndarray
    evaluation_cost: float | None = None

    @property
    def deltas(self) -> np.ndarray:
        """Effective noise theta_k - theta after clipping, (K, D)."""
        return self.samples - self.theta

    @property
    def rollout_costs(self) -> np.ndarray:
        """Total cost of each rollout, sum_i c[k, i], (K,)."""
        return self.costs.sum(axis=1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable (Python floats round-trip exactly through JSON)."""
        return {
            "index": self.index,
            "theta": self.theta.tolist(),
            "samples": self.samples.tolist(),
            "costs": self.costs.tolist(),
            "S": self.S.tolist(),
            "P": self.P.tolist(),
            "dtheta": self.dtheta.tolist(),
            "theta_new": self.theta_new.tolist(),
            "sigma": self.sigma.tolist(),
            "evaluation_cost": self.evaluation_cost,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PI2Update:
        """Inverse of :meth:`to_dict`."""
        ev = d["evaluation_cost"]
        return cls(
            index=int(d["index"]),
            theta=frozen(np.asarray(d["theta"], dtype=float)),
            samples=frozen(np.asarray(d["samples"], dtype=float)),
            costs=frozen(np.asarray(d["costs"], dtype=float)),
            S=frozen(np.asarray(d["S"], dtype=float)),
            P=frozen(np.asarray(d["P"], dtype=float)),
            dtheta=frozen(np.asarray(d["dtheta"], dtype=float)),
            theta_new=frozen(np.asarray(d["theta_new"], dtype=float)),
            sigma=frozen(np.asarray(d["sigma"], dtype=float)),
            evaluation_cost=None if ev is None else float(ev),
        )


@dataclass(frozen=True)
class PI2Result:
    """Outcome of :func:`minimize`: final theta, every update, and the evaluation costs
    (one per update, empty if no ``evaluate`` was given)."""

    theta: np.ndarray
    history: list[PI2Update] = field(default_factory=list)
    evaluation_costs: list[float] = field(default_factory=list)
