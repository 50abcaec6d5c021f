"""The convergence rule: after how many updates a learning run counts as converged (Table 2's
"updates to converge"). A documented constant, not fitted to the paper's numbers."""

from __future__ import annotations

from collections.abc import Sequence

CONVERGE_BAND = 0.05
"""Updates to converge: the first update whose evaluation is stable for all N steps with a
cost within this fraction of the lowest cost of an evaluation that walks all N steps (with
w1 > 0, as here, the learned gait's)."""


def updates_to_converge(costs: Sequence[float], stable_steps: Sequence[int], n_steps: int) -> int:
    """The first update whose evaluation walks all ``n_steps`` with a cost within
    ``CONVERGE_BAND`` of the lowest cost among the evaluations that do (with w1 > 0 a fall
    costs more than any walk, so that is the learned gait, ``Learner.result``); the last
    (stop) index if no evaluation walks all ``n_steps``.

    Measured against the learned gait, not the last evaluation: the result is the best
    evaluated gait, and a later update that strays (PI^2's mean can land just past the
    shortest stable step) does not undo having reached it.
    """
    if not costs or len(costs) != len(stable_steps):
        raise ValueError("costs and stable_steps must be equally long and not empty")
    walked = [c for c, m in zip(costs, stable_steps, strict=True) if m == n_steps]
    if not walked:
        return len(costs) - 1
    best = min(walked)
    return next(
        i
        for i, (c, m) in enumerate(zip(costs, stable_steps, strict=True))
        if m == n_steps and c <= best + CONVERGE_BAND * abs(best)
    )
