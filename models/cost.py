"""The episode cost: per metre walked (the default), or eq. (7) in the paper's raw or a
normalised form.

Eq. (7): R = w1 (N - m) + w2/m sum_i r_i + w3/m sum_i Vp_i over the m stable steps, with
r_i the mean crutch ground-reaction force of step i (eq. 8) and Vp_i the variance of the trunk
pitch during step i.

``form="paper"`` is eq. (7) as printed, r_i in newtons and Vp_i in deg^2. With w = 1/3 each,
a crutch load of hundreds of newtons swamps the other terms, so a gait that falls on its first
step (m = 0, no comfort terms) looks cheaper than any gait that walks.

``form="normalised"`` fixes that. The brief asks for normalised terms (crutch load as a
fraction of body weight, pitch variance in deg^2, falls as N - m) such that any gait that falls
costs more than any that completes N steps; with the pitch variance unbounded in deg^2 and a
fall charged w1 per step only, a gait that walks with a wobbly trunk would cost more than one
that falls. So, our choices beyond the brief's words:
- the crutch load is taken as a fraction of body weight, ``r_i / (M g)``, capped at 1;
- the pitch variance as a fraction of ``PITCH_VARIANCE_REF_DEG2`` (100 deg^2), capped at 1;
- every step not completed costs the sum of the weights: the fall weight plus the most that a
  completed step can cost on each comfort term;
- the step that failed costs up to as much again, in proportion to its shortfall: how far its
  swing foot ended from an acceptable landing, relative to ``SHORTFALL_REF_M``. Without it,
  every rollout that fails in the same step costs the same and PI^2 learns nothing from them
  (eq. 10 gives them equal weight), so a start where all nearby gaits fail could never leave.
A completed episode then costs at most ``w2 + w3``, and an episode that falls at least
``w1 + w2 + w3``, so with any w1 > 0 every gait that falls costs more than every gait that
completes N steps.

``form="per_metre"`` (the default) rates what a metre walked costs. Eq. (7) averages per step
over a fixed N, so nothing rewards distance: PI^2 drives it to the shortest step that stays
stable, though a step half as long needs about twice the crutch impulse per metre. Over the
m stable steps, with D the trunk's advance (m) and W the body weight (patient and exoskeleton,
N), three comfort terms, each capped at 1:
- crutches (w2): the crutch impulse per metre, sum_i J_i / (W D) in BW s/m, over
  ``IMPULSE_REF_BW_S_PER_M``;
- trunk (w3): the mean pitch variance over ``PITCH_VARIANCE_REF_DEG2``, as normalised;
- joints (w4): the motors' positive work per metre and body weight, sum_i E_i / (W D) (a
  mechanical cost of transport, dimensionless), over ``WORK_REF``.
A trunk that did not advance (D <= 0) costs 1 on both per-metre terms. Falls cost as in the
normalised form, each step not completed w1 + w2 + w3 + w4, so again every gait that falls
costs more than every gait that walks N steps. The per-metre terms are ratios of sums: a
stable step's share of them is its share of the impulse and of the work.

The eq. (7) forms have no joint-work term: their weights must have w4 = 0 (``EQ7_WEIGHTS``).

PI^2 wants per-step costs that add up to R: ``step_costs`` charges each stable step its share
of the comfort terms and each step not taken its share of the fall term.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from exogait.models.checks import finite, in_range, integer_at_least, non_negative, positive
from exogait.models.limits import MAX_WEIGHT

CostForm = Literal["per_metre", "normalised", "paper"]
COST_FORMS: tuple[str, ...] = get_args(CostForm)
DEFAULT_COST_FORM: CostForm = "per_metre"

PITCH_VARIANCE_REF_DEG2: float = 100.0
"""Pitch variance that counts as the worst comfort, deg^2 (a 10 deg standard deviation)."""
IMPULSE_REF_BW_S_PER_M: float = 20.0
"""Crutch impulse per metre that counts as the worst, BW s/m: the whole body weight on the
crutches at 5 cm/s, or a fifth of it at 1 cm/s. This model's gaits need about 5-12."""
WORK_REF: float = 2.0
"""Positive joint work per metre and body weight that counts as the worst (dimensionless):
the body weight lifted by two metres for every metre walked."""

GRAVITY_M_S2: float = 9.81
WEIGHT_NAMES = ("w1", "w2", "w3", "w4")


def check_cost_form(form: str) -> CostForm:
    """``form`` if it is one of the cost forms, else a ValueError naming ``cost_form``."""
    if form not in COST_FORMS:
        raise ValueError(f"cost_form must be one of {', '.join(COST_FORMS)}, got {form!r}")
    return form  # type: ignore[return-value]


@dataclass(frozen=True)
class CostWeights:
    """The weights w1 (falls), w2 (crutches), w3 (trunk pitch variance) of eq. (7) and w4
    (joint work, the per-metre form's only), each in [0, ``MAX_WEIGHT``], not all zero."""

    w1: float = 0.25
    w2: float = 0.25
    w3: float = 0.25
    w4: float = 0.25

    def __post_init__(self) -> None:
        for name in WEIGHT_NAMES:
            in_range(name, getattr(self, name), 0.0, MAX_WEIGHT)
        if self.total <= 0.0:
            raise ValueError("weights w1, w2, w3, w4 must not all be zero")

    @property
    def total(self) -> float:
        """The cost of one step not completed, before its shortfall (normalised forms)."""
        return self.w1 + self.w2 + self.w3 + self.w4

    def check_form(self, form: str) -> CostWeights:
        """These weights if ``form`` is a cost form with a term for each, else ValueError."""
        if check_cost_form(form) != "per_metre" and self.w4 != 0.0:
            raise ValueError(
                f"w4 (joint work) is a term of the per-metre cost only; eq. (7) ({form}) has "
                f"none, so w4 must be 0, got {self.w4:g}"
            )
        return self

    @classmethod
    def parse(cls, text: str) -> CostWeights:
        """Weights from ``"w1,w2,w3,w4"``, or ``"w1,w2,w3"`` (w4 = 0: eq. (7)'s three terms),
        as the CLI takes them."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) not in (3, 4):
            raise ValueError(
                f"weights must be four numbers w1,w2,w3,w4 (three for eq. (7)), got {text!r}"
            )
        numbers = [finite(f"w{i + 1}", p) for i, p in enumerate(parts)]
        return cls(*numbers, *([0.0] if len(numbers) == 3 else []))


EQ7_WEIGHTS = CostWeights(1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0)
"""Eq. (7)'s weights as the paper sets them: a third each, and no joint-work term."""


def default_weights(form: str) -> CostWeights:
    """The weights of a request that names none: a quarter each per metre, else eq. (7)'s."""
    return CostWeights() if form == "per_metre" else EQ7_WEIGHTS


SHORTFALL_REF_M: float = 0.3
"""A failed step's shortfall (m) at which its extra fall cost is full: about a stride."""


@dataclass(frozen=True)
class StepCostInput:
    """What the cost needs of one step: stable or not, r_i (N), Vp_i (deg^2), for a failed
    step how far (m) its swing foot ended from an acceptable landing, and for the per-metre
    form the step's crutch impulse (N s), the motors' positive work (J) and the trunk's
    advance (m), NaN where only eq. (7)'s inputs are known."""

    stable: bool
    crutch_load_n: float
    pitch_variance_deg2: float
    shortfall_m: float = 0.0
    crutch_impulse_n_s: float = math.nan
    positive_work_j: float = math.nan
    advance_m: float = math.nan


def stable_steps(steps: Sequence[StepCostInput], n_steps: int) -> int:
    """m: the number of stable steps before the first unstable one (at most N)."""
    m = 0
    for step in steps[:n_steps]:
        if not step.stable:
            break
        m += 1
    return m


def _weight_n(body_mass_kg: float | None, form: str) -> float:
    if body_mass_kg is None:
        raise ValueError(f"body_mass_kg is needed for the {form} cost")
    return positive("body_mass_kg", body_mass_kg) * GRAVITY_M_S2


def _comfort_terms(
    steps: Sequence[StepCostInput], form: str, body_mass_kg: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step crutch-load and pitch terms of eq. (7), in the units of ``form``."""
    r = np.array([non_negative("crutch_load_n", s.crutch_load_n) for s in steps], dtype=float)
    vp = np.array(
        [non_negative("pitch_variance_deg2", s.pitch_variance_deg2) for s in steps], dtype=float
    )
    if form == "paper":
        return r, vp
    weight_n = _weight_n(body_mass_kg, form)
    return np.minimum(r / weight_n, 1.0), np.minimum(vp / PITCH_VARIANCE_REF_DEG2, 1.0)


def _shares(values: np.ndarray) -> np.ndarray:
    """Each step's share of a sum (equal shares if the sum is zero)."""
    total = float(values.sum())
    return values / total if total > 0 else np.full(len(values), 1.0 / len(values))


def _per_metre_costs(
    steps: Sequence[StepCostInput], weights: CostWeights, body_mass_kg: float | None
) -> np.ndarray:
    """The per-metre form's costs of the stable ``steps`` (module docstring)."""
    weight_n = _weight_n(body_mass_kg, "per_metre")
    impulse = np.array([non_negative("crutch_impulse_n_s", s.crutch_impulse_n_s) for s in steps])
    work = np.array([non_negative("positive_work_j", s.positive_work_j) for s in steps])
    advance = float(sum(finite("advance_m", s.advance_m) for s in steps))
    vp = np.array([non_negative("pitch_variance_deg2", s.pitch_variance_deg2) for s in steps])
    if advance > 0:
        crutches = min(impulse.sum() / (weight_n * advance) / IMPULSE_REF_BW_S_PER_M, 1.0)
        joints = min(work.sum() / (weight_n * advance) / WORK_REF, 1.0)
    else:
        crutches = joints = 1.0
    trunk = np.minimum(vp / PITCH_VARIANCE_REF_DEG2, 1.0) / len(steps)
    return (
        weights.w2 * crutches * _shares(impulse)
        + weights.w4 * joints * _shares(work)
        + weights.w3 * trunk
    )


def step_costs(
    steps: Sequence[StepCostInput],
    n_steps: int,
    weights: CostWeights | None = None,
    form: CostForm = DEFAULT_COST_FORM,
    body_mass_kg: float | None = None,
) -> np.ndarray:
    """Per-step costs c_i, i = 0..N-1, that sum to R (``form``, module docstring).

    ``steps`` are the steps the episode took (it stops at the first fall, so it may be shorter
    than N). Stable steps share the comfort terms; each of the N - m steps not completed
    carries the fall term (w1 in the paper form, the sum of the weights otherwise).
    ``weights`` default to ``default_weights(form)``.
    """
    weights = (default_weights(form) if weights is None else weights).check_form(form)
    n = integer_at_least("n_steps", n_steps, 1)
    if len(steps) > n:
        raise ValueError(f"steps has {len(steps)} entries, more than n_steps = {n}")
    m = stable_steps(steps, n)
    fall = weights.w1 if form == "paper" else weights.total
    c = np.full(n, fall, dtype=float)
    if form == "per_metre":
        if m > 0:
            c[:m] = _per_metre_costs(steps[:m], weights, body_mass_kg)
    else:
        r, vp = _comfort_terms(steps[:m], form, body_mass_kg)
        if m > 0:
            c[:m] = (weights.w2 * r + weights.w3 * vp) / m
    if form != "paper" and m < len(steps):
        shortfall = non_negative("shortfall_m", steps[m].shortfall_m)
        c[m] = fall * (1.0 + min(shortfall / SHORTFALL_REF_M, 1.0))
    return c


def episode_cost(
    steps: Sequence[StepCostInput],
    n_steps: int,
    weights: CostWeights | None = None,
    form: CostForm = DEFAULT_COST_FORM,
    body_mass_kg: float | None = None,
) -> float:
    """The cost R of one episode of N steps (see the module docstring for the forms)."""
    return float(np.sum(step_costs(steps, n_steps, weights, form, body_mass_kg)))
