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

Robust rating: with ``robust_runs`` M > 1 each candidate walks M perturbed episodes, the same M
worlds for every candidate of an update (``run_seeds``), and is rated by their mean or CVaR
(``learning_records.py``). Certification: with ``certify_runs`` R > 0, once the learning has
stopped, ``next_batch`` gives the R perturbed 10-step episodes of the cheapest evaluated
candidate that walked all N steps, and the next cheapest until one walks 95 % of them (at most
``certify_candidates``); ``tell`` then makes no update (it answers None).

The result (``Learner.result``) is the first candidate that passed its certification, else the
best evaluated theta, not the last: the update whose evaluation cost least (the earliest of
equals). The simulation is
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

import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from exogait.models.certification import (
    CERTIFICATION_STEPS,
    MAX_RUNS,
    CertificationCheck,
    CheckRuns,
)
from exogait.models.checks import finite, in_range, integer_at_least, non_negative, positive
from exogait.models.cost import DEFAULT_COST_FORM, CostForm, CostWeights
from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.learning_records import RISKS, EpisodeSummary, Risk, UpdateRecord
from exogait.models.limits import MAX_ROBUST_RUNS, MAX_SEED
from exogait.models.patient import Exoskeleton, Patient
from exogait.models.perturbation import Perturbation, perturbed
from exogait.models.pi2 import PI2
from exogait.models.pi2_config import (
    DEFAULT_KT_HIGH,
    DEFAULT_KT_LOW,
    DEFAULT_KT_SIGMA,
    DEFAULT_KT_SIGMA_DECAY,
    DEFAULT_LAMBDA,
    PI2Config,
)

MAX_CERTIFY_CANDIDATES = 10
CERTIFY_PASS = 0.95
"""The fraction of certification runs that must walk all 10 steps (issue 24's 95 of 100)."""
CERTIFY_FIRST_SEED = 0
"""A job certifies on the seeds ``exogait certify`` walks by default, 0 to R - 1: anyone can
walk its certification again."""


def run_seeds(seed: int, update: int, runs: int) -> list[int]:
    """The seeds of the ``runs`` perturbed worlds of update ``update`` of a job seeded
    ``seed``: the same for every candidate of the update (common random numbers), new for
    every update, independent of the exploration's stream."""
    state = np.random.SeedSequence([seed, update, 0x524F42]).generate_state(runs)
    return [int(x) % (MAX_SEED + 1) for x in state]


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
    robust_runs: int = 1
    """M: the perturbed episodes that rate each candidate, the same M worlds for every
    candidate of an update (common random numbers); 1: one noise-free episode, the paper's."""
    risk: Risk = "mean"
    """How M runs rate a candidate: their mean, or "cvar", the mean of the worst fifth."""
    perturbation: Perturbation = field(default_factory=Perturbation)
    """The worlds of the robust runs and of the certification (``perturbation.py``)."""
    certify_runs: int = 0
    """R: the perturbed 10-step episodes that certify the result (0: no certification)."""
    certify_pass: float = CERTIFY_PASS
    certify_candidates: int = 3
    """The best evaluated candidates certified in turn until one passes."""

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
        base = self.episode(self.k0, self.t0)  # validates slope, N and the patient
        integer_at_least("robust_runs", self.robust_runs, 1)
        in_range("robust_runs", self.robust_runs, 1, MAX_ROBUST_RUNS)
        if self.risk not in RISKS:
            raise ValueError(f"risk must be one of {', '.join(RISKS)}, got {self.risk!r}")
        if self.risk == "cvar" and self.robust_runs == 1:
            raise ValueError("risk cvar needs robust_runs of 2 or more: one run is its own CVaR")
        integer_at_least("certify_runs", self.certify_runs, 0)
        in_range("certify_runs", self.certify_runs, 0, MAX_RUNS)
        in_range("certify_pass", self.certify_pass, 0.0, 1.0)
        if self.certify_pass == 0.0:
            raise ValueError("certify_pass must be above 0: every gait would pass")
        integer_at_least("certify_candidates", self.certify_candidates, 1)
        in_range("certify_candidates", self.certify_candidates, 1, MAX_CERTIFY_CANDIDATES)
        if self.robust_runs > 1 or self.certify_runs > 0:
            if self.perturbation.perturbs_nothing:
                raise ValueError(
                    "perturbation perturbs nothing: every robust or certification run would "
                    "walk the same episode"
                )
            self.perturbation.check_base(base)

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
        if "perturbation" in fields:  # (specs stored before robust learning rate one run)
            p = dict(fields["perturbation"])
            if p.get("friction_range") is not None:
                p["friction_range"] = tuple(p["friction_range"])
            fields["perturbation"] = Perturbation(**p)
        fields["sigma"] = tuple(fields["sigma"])
        fields["low"] = tuple(fields["low"])
        fields["high"] = tuple(fields["high"])
        return cls(**fields)


class Learner:
    """PI^2 over episodes as an ask/tell loop with exact checkpoints (module docstring)."""

    def __init__(self, spec: LearnSpec) -> None:
        self.spec = spec
        self._pi2 = PI2(spec.pi2_config(), [spec.k0, spec.t0])
        self.history: list[UpdateRecord] = []
        self.stop_reason: str | None = None
        self.certifications: list[dict[str, Any]] = []
        """Each certified candidate in turn: ``Certification.as_dict()`` with its ``update``
        and whether it ``passed``."""

    @property
    def done(self) -> bool:
        """The learning has stopped and no certification is left to walk."""
        return self.stop_reason is not None and self._to_certify() is None

    @property
    def certifying(self) -> bool:
        """The learning has stopped and the next batch certifies a candidate."""
        return self.stop_reason is not None and self._to_certify() is not None

    @property
    def theta(self) -> tuple[float, float]:
        """The current mean of the gait parameters [k, t]."""
        return (float(self._pi2.theta[0]), float(self._pi2.theta[1]))

    @property
    def final_update(self) -> bool:
        """True when the next batch only evaluates the last theta."""
        return len(self.history) >= self.spec.n_updates

    def rated_episodes(self, thetas: list[tuple[float, float]], update: int) -> list[EpisodeSpec]:
        """The episodes that rate each of ``thetas`` in update ``update``: one, or M perturbed
        runs in the same M worlds for each (``robust_runs``)."""
        spec = self.spec
        if spec.robust_runs == 1:
            return [spec.episode(k, t) for k, t in thetas]
        seeds = run_seeds(spec.seed, update, spec.robust_runs)
        return [
            perturbed(spec.episode(k, t), spec.perturbation, seed)
            for k, t in thetas
            for seed in seeds
        ]

    def next_batch(self) -> list[EpisodeSpec]:
        """The episodes to walk next: the evaluation at theta first, then the K rollouts (each
        rated by ``robust_runs`` episodes, in order); once the learning has stopped, the
        certification of the next candidate (``certifying``)."""
        if self.done:
            raise RuntimeError("the learning job is finished")
        if self.certifying:
            return self.certification_check().specs()
        thetas = [self.theta]
        if not self.final_update:
            thetas += [(float(k), float(t)) for k, t in self._pi2.ask()]
        return self.rated_episodes(thetas, len(self.history))

    def tell(self, results: list[EpisodeResult]) -> UpdateRecord | None:
        """Take the batch's results (in ``next_batch`` order) and make the update; None for
        a certification batch, which makes none."""
        if self.certifying:
            self._tell_certification(results)
            return None
        runs = self.spec.robust_runs
        expected = runs * (1 if self.final_update else 1 + self.spec.n_rollouts)
        if len(results) != expected:
            raise ValueError(f"results must have {expected} episodes, got {len(results)}")
        rated = [
            EpisodeSummary.of_runs(results[i : i + runs], self.spec.risk)
            for i in range(0, len(results), runs)
        ]
        evaluation, rollouts = rated[0], tuple(rated[1:])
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

    # -- certification -----------------------------------------------------------------------

    def _to_certify(self) -> UpdateRecord | None:
        """The next candidate to certify: the cheapest evaluated update not certified yet
        whose evaluation walked all N steps (in every run), while none has passed and fewer
        than ``certify_candidates`` were tried; None when there is none."""
        spec = self.spec
        if spec.certify_runs == 0 or any(c["passed"] for c in self.certifications):
            return None
        if len(self.certifications) >= spec.certify_candidates:
            return None
        tried = {tuple(c["theta"]) for c in self.certifications}
        ranked = sorted(self.history, key=lambda u: (u.evaluation.cost, u.index))
        for u in ranked:
            if u.evaluation.m == spec.n_steps and u.theta not in tried:
                return u
        return None

    def certification_check(self, update: UpdateRecord | None = None) -> CertificationCheck:
        """The certification of ``update`` (the next candidate by default): R perturbed
        10-step episodes of its gait, seeds ``CERTIFY_FIRST_SEED`` on."""
        u = update if update is not None else self._to_certify()
        if u is None:
            raise RuntimeError("there is no candidate to certify")
        base = dataclasses.replace(self.spec.episode(*u.theta), n_steps=CERTIFICATION_STEPS)
        return CertificationCheck(
            base, self.spec.certify_runs, self.spec.perturbation, first_seed=CERTIFY_FIRST_SEED
        )

    def _tell_certification(self, results: list[EpisodeResult]) -> None:
        u = self._to_certify()
        assert u is not None  # (certifying)
        check = self.certification_check(u)
        if len(results) != check.runs:
            raise ValueError(f"results must have {check.runs} episodes, got {len(results)}")
        certification = CheckRuns(check, tuple(results)).certification
        passed = certification.walked >= self.spec.certify_pass * certification.runs
        self.certifications.append(
            {**certification.as_dict(), "update": u.index, "theta": list(u.theta),
             "passed": bool(passed)}
        )  # fmt: skip

    @property
    def result(self) -> UpdateRecord:
        """The job's result: the certified candidate if one passed, else the update whose
        evaluation cost least so far (module docstring)."""
        if not self.history:
            raise RuntimeError("no update has been evaluated yet")
        for c in self.certifications:
            if c["passed"]:
                return self.history[c["update"]]
        return min(self.history, key=lambda u: u.evaluation.cost)

    @property
    def result_certification(self) -> dict[str, Any] | None:
        """The certification of ``result``'s gait, if it was certified (passed or not)."""
        index = self.result.index
        return next((c for c in self.certifications if c["update"] == index), None)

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
            "certifications": [dict(c) for c in self.certifications],
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Learner:
        learner = cls(LearnSpec.from_dict(state["spec"]))
        learner._pi2 = PI2.from_state_dict(state["pi2"])
        learner.history = [UpdateRecord.from_dict(u) for u in state["history"]]
        learner.stop_reason = state["stop_reason"]
        learner.certifications = list(state.get("certifications", []))
        return learner
