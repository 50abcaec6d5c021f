"""A gait's margin (``server/jitter.py``): the runs are the single episodes of their seeds."""

import math
import re

import pytest

from exogait.models.episode import EpisodeSpec, run_episode
from exogait.models.jitter import MAX_RUNS, JitterCheck, walk_check


@pytest.mark.slow
def test_a_check_walks_one_jittered_episode_per_seed_and_counts_the_whole_walks() -> None:
    # A learned gait of the README's table on 12 degrees: with 2 mm of jitter some of seeds
    # 3-5 fall and some walk, so the count is not all or nothing.
    base = EpisodeSpec(k=1.894, t=0.038, n_steps=6)
    check = JitterCheck(base, runs=3, jitter_m=0.002, first_seed=3)
    specs = check.specs()
    assert [s.seed for s in specs] == [3, 4, 5] == list(check.seeds)
    assert {(s.crutch_jitter_m, s.record, s.k, s.t) for s in specs} == {
        (0.002, False, 1.894, 0.038)
    }
    outcome = walk_check(check, lambda batch: [run_episode(s) for s in batch])
    singles = [run_episode(EpisodeSpec(k=1.894, t=0.038, n_steps=6, seed=s,
                                       crutch_jitter_m=0.002, record=False))
               for s in (3, 4, 5)]  # fmt: skip
    assert [r.metrics() for r in outcome.results] == [r.metrics() for r in singles]
    walked = sum(r.m == 6 for r in singles)
    assert 0 < walked < 3  # as the comment above says: the count is not all or nothing
    assert outcome.walked_all_steps == walked
    assert outcome.summary() == (
        f"walked all 6 steps in {walked} of 3 runs (crutch jitter 0.002 m SD, seeds 3-5)"
    )


@pytest.mark.parametrize(
    ("fields", "says"),
    [
        ({"runs": 0}, "runs must be in"),
        ({"runs": MAX_RUNS + 1}, "runs must be in"),
        ({"runs": 2.0}, "runs must be an integer"),
        ({"runs": True}, "runs must be an integer"),
        ({"jitter_m": 0.0}, "without jitter every run walks the same"),
        ({"jitter_m": math.nan}, "jitter_m must be in"),
        ({"jitter_m": 1.0}, "jitter_m must be in"),
        ({"first_seed": -1}, "first_seed must be in"),
        (
            {"first_seed": 2**31 - 2, "runs": 3},
            "first_seed must be in [0, 2147483645] for 3 runs (one seed each, from it up to at "
            "most 2147483647), got 2147483646",
        ),
    ],
)
def test_a_check_that_could_not_walk_as_asked_is_refused(fields: dict, says: str) -> None:
    with pytest.raises(ValueError, match=re.escape(says)):
        JitterCheck(EpisodeSpec(), **fields)
