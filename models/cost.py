"""The episode cost of eq. (7), from per-step metrics, in the paper's raw form and a normalised one.

Eq. (7): R = w1 (N - m) + w2/m sum_i r_i + w3/m sum_i Vp_i over the m stable steps, with
r_i the mean crutch ground-reaction force of step i (eq. 8) and Vp_i the variance of the trunk
pitch during step i.

``form="paper"`` is eq. (7) as printed, r_i in newtons and Vp_i in deg^2. With w = 1/3 each,
a crutch load of hundreds of newtons swamps the other terms, so a gait that falls on its first
step (m = 0, no comfort terms) looks cheaper than any gait that walks.

``form="normalised"`` (the default) fixes that. The brief asks for normalised terms (crutch
load as a fraction of body weight, pitch variance in deg^2, falls as N - m) such that any gait
that falls costs more than any that completes N steps; with the pitch variance unbounded in
deg^2 and a fall charged w1 per step only, a gait that walks with a wobbly trunk would cost
more than one that falls. So, our choices beyond the brief's words:
- the crutch load is taken as a fraction of body weight, ``r_i / (M g)``, capped at 1;
- the pitch variance as a fraction of ``PITCH_VARIANCE_REF_DEG2`` (100 deg^2), capped at 1;
- every step not completed costs ``w1 + w2 + w3``: the fall weight plus the most that a completed
  step can cost on each comfort term;
- the step that failed costs up to as much again, in proportion to its shortfall: how far its
  swing foot ended from an acceptable landing, relative to ``SHORTFALL_REF_M``. Without it,
  every rollout that fails in the same step costs the same and PI^2 learns nothing from them
  (eq. 10 gives them equal weight), so a start where all nearby gaits fail could never leave.
A completed episode then costs at most ``w2 + w3``, and an episode that falls at least
``w1 + w2 + w3``, so with any w1 > 0 every gait that falls costs more than every gait that
completes N steps.

PI^2 wants per-step costs that add up to R: ``step_costs`` charges each stable step its share
of the comfort terms and each step not taken its share of the fall term.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from exogait.models.checks import finite, in_range, integer_at_least, non_negative, positive
from exogait.models.limits import MAX_WEIGHT

CostForm = Literal["normalised", "paper"]

PITCH_VARIANCE_REF_DEG2: float = 100.0
"""Pitch variance that counts as the worst comfort, deg^2 (a 10 deg standard deviation)."""

GRAVITY_M_S2: float = 9.81


@dataclass(frozen=True)
class CostWeights:
    """The weights w1 (falls), w2 (crutch load), w3 (trunk pitch variance) of eq. (7), each in
    [0, ``MAX_WEIGHT``] and not all zero."""

    w1: float = 1.0 / 3.0
    w2: float = 1.0 / 3.0
    w3: float = 1.0 / 3.0

    def __post_init__(self) -> None:
        for name in ("w1", "w2", "w3"):
            in_range(name, getattr(self, name), 0.0, MAX_WEIGHT)
        if self.w1 + self.w2 + self.w3 <= 0.0:
            raise ValueError("weights w1, w2, w3 must not all be zero")

    @classmethod
    def parse(cls, text: str) -> CostWeights:
        """Weights from ``"w1,w2,w3"``, as the CLI takes them."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 3:
            raise ValueError(f"weights must be three numbers w1,w2,w3, got {text!r}")
        return cls(*(finite(f"w{i + 1}", p) for i, p in enumerate(parts)))


SHORTFALL_REF_M: float = 0.3
"""A failed step's shortfall (m) at which its extra fall cost is full: about a stride."""


@dataclass(frozen=True)
class StepCostInput:
    """What eq. (7) needs of one step: stable or not, r_i (N), Vp_i (deg^2), and for a failed
    step how far (m) its swing foot ended from an acceptable landing."""

    stable: bool
    crutch_load_n: float
    pitch_variance_deg2: float
    shortfall_m: float = 0.0


def stable_steps(steps: Sequence[StepCostInput], n_steps: int) -> int:
    """m: the number of stable steps before the first unstable one (at most N)."""
    m = 0
    for step in steps[:n_steps]:
        if not step.stable:
            break
        m += 1
    return m


def _comfort_terms(
    steps: Sequence[StepCostInput], form: CostForm, body_mass_kg: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step crutch-load and pitch terms, in the units of ``form``."""
    r = np.array([non_negative("crutch_load_n", s.crutch_load_n) for s in steps], dtype=float)
    vp = np.array(
        [non_negative("pitch_variance_deg2", s.pitch_variance_deg2) for s in steps], dtype=float
    )
    if form == "paper":
        return r, vp
    if form != "normalised":
        raise ValueError(f"form must be 'normalised' or 'paper', got {form!r}")
    if body_mass_kg is None:
        raise ValueError("body_mass_kg is needed for the normalised cost")
    weight_n = positive("body_mass_kg", body_mass_kg) * GRAVITY_M_S2
    return np.minimum(r / weight_n, 1.0), np.minimum(vp / PITCH_VARIANCE_REF_DEG2, 1.0)


def step_costs(
    steps: Sequence[StepCostInput],
    n_steps: int,
    weights: CostWeights = CostWeights(),
    form: CostForm = "normalised",
    body_mass_kg: float | None = None,
) -> np.ndarray:
    """Per-step costs c_i, i = 0..N-1, that sum to R of eq. (7).

    ``steps`` are the steps the episode took (it stops at the first fall, so it may be shorter
    than N). Stable steps share the comfort terms w2/m r_i + w3/m Vp_i; each of the N - m
    steps not completed carries the fall term (w1 in the paper form, w1 + w2 + w3 normalised).
    """
    n = integer_at_least("n_steps", n_steps, 1)
    if len(steps) > n:
        raise ValueError(f"steps has {len(steps)} entries, more than n_steps = {n}")
    m = stable_steps(steps, n)
    r, vp = _comfort_terms(steps[:m], form, body_mass_kg)
    fall = weights.w1 if form == "paper" else weights.w1 + weights.w2 + weights.w3
    c = np.full(n, fall, dtype=float)
    if m > 0:
        c[:m] = (weights.w2 * r + weights.w3 * vp) / m
    if form == "normalised" and m < len(steps):
        shortfall = non_negative("shortfall_m", steps[m].shortfall_m)
        c[m] = fall * (1.0 + min(shortfall / SHORTFALL_REF_M, 1.0))
    return c


def episode_cost(
    steps: Sequence[StepCostInput],
    n_steps: int,
    weights: CostWeights = CostWeights(),
    form: CostForm = "normalised",
    body_mass_kg: float | None = None,
) -> float:
    """The cost R of eq. (7) of one episode of N steps (see the module docstring for the forms)."""
    return float(np.sum(step_costs(steps, n_steps, weights, form, body_mass_kg)))
