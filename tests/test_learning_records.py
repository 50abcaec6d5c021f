"""A candidate's summary over its perturbed runs (``models/learning_records.py``): the mean
and the CVaR of the worst fifth, by hand, over real episodes."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from exogait.models.episode import EpisodeResult, EpisodeSpec, run_episode
from exogait.models.learning_records import EpisodeSummary, UpdateRecord
from exogait.models.perturbation import Perturbation, perturbed

BASE = EpisodeSpec(k=1.53, t=0.13, slope_deg=12.0, n_steps=3, record=False)
"""A long step on 12 degrees: some perturbed runs fall, some walk."""


@cache
def runs() -> tuple[EpisodeResult, ...]:
    return tuple(run_episode(perturbed(BASE, Perturbation(), seed)) for seed in range(10))


def test_one_run_is_summarised_as_its_episode() -> None:
    one = runs()[0]
    assert EpisodeSummary.of_runs([one]) == EpisodeSummary.of(one)
    assert EpisodeSummary.of(one).runs == 1 and EpisodeSummary.of(one).walked is None


def test_the_mean_of_the_runs_by_hand() -> None:
    results = list(runs())
    s = EpisodeSummary.of_runs(results, "mean")
    costs = [r.cost for r in results]
    assert s.cost == pytest.approx(np.mean(costs), rel=1e-12)
    assert sum(s.step_costs) == pytest.approx(s.cost, rel=1e-12)  # PI^2's per-step costs
    assert s.m == min(r.m for r in results) and s.runs == 10
    assert s.walked == sum(r.m == BASE.n_steps for r in results)
    assert 0 < s.walked < 10, "the test needs runs that fall and runs that walk"
    assert s.fall is not None and s.fall.startswith(f"{10 - s.walked} of 10 runs fell: ")


def test_cvar_is_the_mean_of_the_worst_fifth() -> None:
    results = list(runs())
    s = EpisodeSummary.of_runs(results, "cvar")
    worst = sorted((r.cost for r in results), reverse=True)[: math.ceil(0.2 * 10)]
    assert s.cost == pytest.approx(np.mean(worst), rel=1e-12)
    assert s.cost >= EpisodeSummary.of_runs(results, "mean").cost
    assert sum(s.step_costs) == pytest.approx(s.cost, rel=1e-12)
    # two of four runs: CVaR of the worst fifth is the worst one (at least one run)
    four = results[:4]
    assert EpisodeSummary.of_runs(four, "cvar").cost == max(r.cost for r in four)


def test_bad_runs_are_refused() -> None:
    with pytest.raises(ValueError, match="at least one run"):
        EpisodeSummary.of_runs([])
    with pytest.raises(ValueError, match="risk must be one of mean, cvar"):
        EpisodeSummary.of_runs(list(runs()[:2]), "worst")


def test_a_record_of_before_robust_learning_reads_as_one_run_each() -> None:
    s = EpisodeSummary.of(runs()[0])
    record = UpdateRecord(0, (1.53, 0.13), s, (s,), None, (0.2, 0.05)).to_dict()
    for summary in (record["evaluation"], *record["rollouts"]):
        del summary["runs"], summary["walked"]
    old = UpdateRecord.from_dict(record)
    assert old.evaluation == s and old.rollouts == (s,)
