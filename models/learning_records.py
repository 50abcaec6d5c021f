"""What a learning job keeps of its episodes: a summary per candidate, a record per update.

A candidate [k, t] is rated by one episode (the paper's noise-free rating) or by M perturbed
episodes (``LearnSpec.robust_runs``: robust learning, issue 24). Over M runs its summary is
their aggregate under the job's ``risk``:

- ``"mean"``: the mean cost, and the mean of the per-step costs (which sum to it);
- ``"cvar"``: the conditional value at risk of the worst ``CVAR_FRACTION`` of the runs (at
  least one): the mean cost of those runs, and the mean of their per-step costs;

and, over all M runs: ``m`` the fewest stable steps (a candidate is stable for N steps only if
every run is), ``walked`` how many runs walked all N steps, the crutch load, pitch variance and
step length their means over the runs that have one, ``fall`` the first fall with how many runs
fell. Read-only and JSON round-trippable (Python floats round-trip exactly through JSON).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal, get_args

import numpy as np

from exogait.models.episode import EpisodeResult

Risk = Literal["mean", "cvar"]
RISKS: tuple[str, ...] = get_args(Risk)
CVAR_FRACTION = 0.2
"""CVaR rates a candidate by its worst fifth of runs (issue 24)."""


def _number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _mean(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return float(np.mean(known)) if known else None


@dataclass(frozen=True)
class EpisodeSummary:
    """What the learning keeps of a candidate's episode, or of its ``runs`` perturbed
    episodes (module docstring): cost, stability and the paper's metrics."""

    k: float
    t: float
    cost: float
    m: int
    crutch_load_n: float | None
    pitch_variance_deg2: float | None
    step_length_m: float | None
    fall: str | None
    step_costs: tuple[float, ...]
    runs: int = 1
    walked: int | None = None
    """How many of the ``runs`` walked all N steps (None for a single noise-free episode)."""

    @classmethod
    def of(cls, result: EpisodeResult) -> EpisodeSummary:
        return cls(
            k=result.spec.k,
            t=result.spec.t,
            cost=float(result.cost),
            m=result.m,
            crutch_load_n=_number(result.mean_crutch_load_n),
            pitch_variance_deg2=_number(result.mean_pitch_variance_deg2),
            step_length_m=float(np.mean([s.g_m for s in result.steps])) if result.steps else None,
            fall=result.fall,
            step_costs=tuple(float(c) for c in result.step_costs),
        )

    @classmethod
    def of_runs(cls, results: list[EpisodeResult], risk: str = "mean") -> EpisodeSummary:
        """The aggregate of one candidate's perturbed runs (module docstring); one run is
        summarised as ``of`` does."""
        if not results:
            raise ValueError("results must hold at least one run")
        if risk not in RISKS:
            raise ValueError(f"risk must be one of {', '.join(RISKS)}, got {risk!r}")
        if len(results) == 1:
            return cls.of(results[0])
        one = [cls.of(r) for r in results]
        costs = np.array([s.cost for s in one])
        if risk == "cvar":
            worst = max(1, math.ceil(CVAR_FRACTION * len(one)))
            # the worst runs, the earliest of equal costs first: the same runs every time
            rated = [one[i] for i in np.argsort(-costs, kind="stable")[:worst]]
        else:
            rated = one
        step_costs = np.mean([s.step_costs for s in rated], axis=0)
        n_steps = len(step_costs)
        fell = [s.fall for s in one if s.fall is not None]
        return cls(
            k=one[0].k,
            t=one[0].t,
            cost=float(np.mean([s.cost for s in rated])),
            m=min(s.m for s in one),
            crutch_load_n=_mean([s.crutch_load_n for s in one]),
            pitch_variance_deg2=_mean([s.pitch_variance_deg2 for s in one]),
            step_length_m=_mean([s.step_length_m for s in one]),
            fall=f"{len(fell)} of {len(one)} runs fell: {fell[0]}" if fell else None,
            step_costs=tuple(float(c) for c in step_costs),
            runs=len(one),
            walked=sum(s.m == n_steps for s in one),
        )


@dataclass(frozen=True)
class UpdateRecord:
    """One update of Table 1: theta evaluated, its rollouts, and the theta it led to.

    ``theta_next`` is None for the last record, which only evaluates the final theta.
    """

    index: int
    theta: tuple[float, float]
    evaluation: EpisodeSummary
    rollouts: tuple[EpisodeSummary, ...]
    theta_next: tuple[float, float] | None
    sigma: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> UpdateRecord:
        def summary(d: dict[str, Any]) -> EpisodeSummary:
            # (histories stored before robust learning have no runs or walked: one run each)
            return EpisodeSummary(**{**d, "step_costs": tuple(d["step_costs"])})

        return cls(
            index=data["index"],
            theta=tuple(data["theta"]),
            evaluation=summary(data["evaluation"]),
            rollouts=tuple(summary(r) for r in data["rollouts"]),
            theta_next=None if data["theta_next"] is None else tuple(data["theta_next"]),
            sigma=tuple(data["sigma"]),
        )
