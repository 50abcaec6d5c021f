"""A learning job's science: PI^2 (``pi2.py``) over HEHA episodes (``episode.py``), Table 1.

Pure and synchronous: ``Learner`` says which episodes to walk next (``next_batch``) and takes
their results (``tell``); whoever runs it decides where the episodes run. Each update walks the
K noisy rollouts around theta together with one noise-free evaluation episode at theta, so the
history has an evaluation of every theta the learning visited, the start included; the last
theta gets an evaluation batch of its own.

Stopping (documented rule): the job stops when its evaluation episode is stable for all N
steps and the evaluation cost changed by less than ``convergence_tol`` (relative) at each of the
last ``convergence_window`` updates, or when ``n_updates`` updates are done. The tolerance is
0.5 %, not 1 %: near the learned gait the cost changes by only about 0.1 per metre of step
length, so a theta still moving 7 mm an update passed a 1 % test, and jobs stopped 5-9 % above
the best cost that other seeds reached (README, "Learning jobs", measured over 24 jobs).

The result (``Learner.result``) is the best evaluated theta, not the last: the update whose
noise-free evaluation episode cost least (the earliest of equals). The simulation is
deterministic, so that cost is exact, and every gait that falls costs more than every gait
that walks all N steps. The learned gaits sit just above the shortest step that stays stable,
where the cost is lowest, and PI^2's last mean can land just past it (in one of those 24 jobs,
on a gait walking 3 of 6 steps one update after a cheaper one walked 6 of 6).

Exploration (sigma) narrows by ``sigma_decay`` only after an update in which some episode of
the batch (the evaluation or a rollout) completed a step. While every gait tried falls in
step 0, the graded fall cost is a poor guide (it is not monotone in the step length: README,
"Learning jobs"), and a schedule that narrows regardless left a held-out seed from [1, 0.3]
trapped in a dip of it with too little noise to leave.

The history is a pure function of the spec: the same spec gives the same history bit for bit,
whatever runs the episodes and however many workers there are, and a learner rebuilt from
``state_dict()`` continues exactly as the original would have.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from exogait.models.checks import finite, integer_at_least, non_negative, positive
from exogait.models.cost import DEFAULT_COST_FORM, CostForm, CostWeights
from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.patient import Exoskeleton, Patient
from exogait.models.pi2 import PI2
from exogait.models.pi2_config import (
    DEFAULT_KT_HIGH,
    DEFAULT_KT_LOW,
    DEFAULT_KT_SIGMA,
    DEFAULT_KT_SIGMA_DECAY,
    DEFAULT_LAMBDA,
    PI2Config,
)


@dataclass(frozen=True)
class LearnSpec:
    """Everything that defines a learning job (the paper's setting by default)."""

    k0: float = 1.53
    t0: float = 0.13
    slope_deg: float = 12.0
    n_steps: int = 6
    n_rollouts: int = 5
    n_updates: int = 20
    sigma: tuple[float, float] = DEFAULT_KT_SIGMA
    sigma_decay: float = DEFAULT_KT_SIGMA_DECAY
    lam: float = DEFAULT_LAMBDA
    low: tuple[float, float] = DEFAULT_KT_LOW
    high: tuple[float, float] = DEFAULT_KT_HIGH
    weights: CostWeights = field(default_factory=CostWeights)
    cost_form: CostForm = DEFAULT_COST_FORM
    patient: Patient = field(default_factory=Patient)
    exoskeleton: Exoskeleton = field(default_factory=Exoskeleton)
    """The device every episode walks in: its masses and motors' torque limits."""
    seed: int = 0
    convergence_tol: float = 0.005
    convergence_window: int = 3

    def __post_init__(self) -> None:
        finite("k0", self.k0)
        finite("t0", self.t0)
        integer_at_least("n_updates", self.n_updates, 1)
        integer_at_least("convergence_window", self.convergence_window, 1)
        non_negative("convergence_tol", self.convergence_tol)
        positive("lam", self.lam)
        object.__setattr__(self, "sigma", tuple(float(x) for x in self.sigma))
        object.__setattr__(self, "low", tuple(float(x) for x in self.low))
        object.__setattr__(self, "high", tuple(float(x) for x in self.high))
        config = self.pi2_config()  # validates K, N, sigma, decay, bounds, seed
        if max(config.sigma) == 0.0:  # PI^2 would try theta alone, update after update
            raise ValueError(f"sigma must not be all zero (no exploration), got {self.sigma}")
        for name, value, lo, hi in (
            ("k0", self.k0, config.low[0], config.high[0]),
            ("t0", self.t0, config.low[1], config.high[1]),
        ):
            if not lo <= value <= hi:
                raise ValueError(f"{name} must be within the bounds [{lo}, {hi}], got {value}")
        self.episode(self.k0, self.t0)  # validates slope, N and the patient

    def pi2_config(self) -> PI2Config:
        """The PI^2 settings of this job."""
        return PI2Config(
            n_rollouts=self.n_rollouts,
            n_steps=self.n_steps,
            lam=self.lam,
            sigma=self.sigma,
            sigma_decay=self.sigma_decay,
            low=self.low,
            high=self.high,
            seed=self.seed,
        )

    def episode(self, k: float, t: float) -> EpisodeSpec:
        """The episode walked for gait parameters [k, t]."""
        return EpisodeSpec(
            k=float(k),
            t=float(t),
            slope_deg=self.slope_deg,
            n_steps=self.n_steps,
            patient=self.patient,
            exoskeleton=self.exoskeleton,
            weights=self.weights,
            cost_form=self.cost_form,
            record=False,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form; ``LearnSpec.from_dict`` rebuilds an equal spec."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnSpec:
        fields = dict(data)
        # (specs stored before the per-metre cost had three weights and an eq. (7) form)
        fields["weights"] = CostWeights(**{"w4": 0.0, **fields["weights"]})
        fields["patient"] = Patient(**fields["patient"])
        if "exoskeleton" in fields:  # (specs stored before it walked the default device)
            fields["exoskeleton"] = Exoskeleton(**fields["exoskeleton"])
        fields["sigma"] = tuple(fields["sigma"])
        fields["low"] = tuple(fields["low"])
        fields["high"] = tuple(fields["high"])
        return cls(**fields)


@dataclass(frozen=True)
class EpisodeSummary:
    """What the learning keeps of an episode: its cost, stability and the paper's metrics."""

    k: float
    t: float
    cost: float
    m: int
    crutch_load_n: float | None
    pitch_variance_deg2: float | None
    step_length_m: float | None
    fall: str | None
    step_costs: tuple[float, ...]

    @classmethod
    def of(cls, result: EpisodeResult) -> EpisodeSummary:
        def number(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return cls(
            k=result.spec.k,
            t=result.spec.t,
            cost=float(result.cost),
            m=result.m,
            crutch_load_n=number(result.mean_crutch_load_n),
            pitch_variance_deg2=number(result.mean_pitch_variance_deg2),
            step_length_m=float(np.mean([s.g_m for s in result.steps])) if result.steps else None,
            fall=result.fall,
            step_costs=tuple(float(c) for c in result.step_costs),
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
            return EpisodeSummary(**{**d, "step_costs": tuple(d["step_costs"])})

        return cls(
            index=data["index"],
            theta=tuple(data["theta"]),
            evaluation=summary(data["evaluation"]),
            rollouts=tuple(summary(r) for r in data["rollouts"]),
            theta_next=None if data["theta_next"] is None else tuple(data["theta_next"]),
            sigma=tuple(data["sigma"]),
        )


class Learner:
    """PI^2 over episodes as an ask/tell loop with exact checkpoints (module docstring)."""

    def __init__(self, spec: LearnSpec) -> None:
        self.spec = spec
        self._pi2 = PI2(spec.pi2_config(), [spec.k0, spec.t0])
        self.history: list[UpdateRecord] = []
        self.stop_reason: str | None = None

    @property
    def done(self) -> bool:
        return self.stop_reason is not None

    @property
    def theta(self) -> tuple[float, float]:
        """The current mean of the gait parameters [k, t]."""
        return (float(self._pi2.theta[0]), float(self._pi2.theta[1]))

    @property
    def final_update(self) -> bool:
        """True when the next batch only evaluates the last theta."""
        return len(self.history) >= self.spec.n_updates

    def next_batch(self) -> list[EpisodeSpec]:
        """The episodes to walk next: the evaluation at theta first, then the K rollouts."""
        if self.done:
            raise RuntimeError("the learning job is finished")
        theta = self.theta
        batch = [self.spec.episode(*theta)]
        if not self.final_update:
            batch += [self.spec.episode(k, t) for k, t in self._pi2.ask()]
        return batch

    def tell(self, results: list[EpisodeResult]) -> UpdateRecord:
        """Take the batch's results (in ``next_batch`` order) and make the update."""
        expected = 1 if self.final_update else 1 + self.spec.n_rollouts
        if len(results) != expected:
            raise ValueError(f"results must have {expected} episodes, got {len(results)}")
        evaluation = EpisodeSummary.of(results[0])
        rollouts = tuple(EpisodeSummary.of(r) for r in results[1:])
        theta, sigma = self.theta, tuple(float(s) for s in self._pi2.sigma)
        theta_next: tuple[float, float] | None = None
        index = len(self.history)
        evals = [u.evaluation for u in self.history] + [evaluation]
        if self._converged(evals):
            self.stop_reason = "converged"
        elif self.final_update:
            self.stop_reason = "update limit"
        else:
            # Exploration narrows only once a gait of the batch completed a step (module doc).
            walked = any(e.m > 0 for e in (evaluation, *rollouts))
            self._pi2.tell(np.array([r.step_costs for r in rollouts]), decay=walked)
            theta_next = self.theta
        record = UpdateRecord(index, theta, evaluation, rollouts, theta_next, sigma)
        self.history.append(record)
        return record

    @property
    def result(self) -> UpdateRecord:
        """The update whose evaluation cost least so far: the job's result (module docstring)."""
        if not self.history:
            raise RuntimeError("no update has been evaluated yet")
        return min(self.history, key=lambda u: u.evaluation.cost)

    def _converged(self, evals: list[EpisodeSummary]) -> bool:
        window = self.spec.convergence_window
        if len(evals) <= window or evals[-1].m < self.spec.n_steps:
            return False
        recent = evals[-window - 1 :]
        return all(
            abs(b.cost - a.cost) <= self.spec.convergence_tol * max(abs(a.cost), 1e-12)
            for a, b in zip(recent, recent[1:], strict=False)
        )

    def state_dict(self) -> dict[str, Any]:
        """A JSON-ready checkpoint of the last completed update."""
        return {
            "spec": self.spec.to_dict(),
            "pi2": self._pi2.state_dict(),
            "history": [u.to_dict() for u in self.history],
            "stop_reason": self.stop_reason,
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Learner:
        learner = cls(LearnSpec.from_dict(state["spec"]))
        learner._pi2 = PI2.from_state_dict(state["pi2"])
        learner.history = [UpdateRecord.from_dict(u) for u in state["history"]]
        learner.stop_reason = state["stop_reason"]
        return learner
