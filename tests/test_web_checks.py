"""The jitter check's line (``web.panels.checks``)."""

from __future__ import annotations

import pytest

from exogait.models.episode import EpisodeSpec, run_episode
from exogait.models.jitter import JitterCheck, walk_check
from exogait.web.panels.checks import check_caption


@pytest.mark.slow
def test_the_jitter_checks_line_says_when_a_gait_is_near_a_fall() -> None:
    def walk(specs: list[EpisodeSpec]) -> list:
        return [run_episode(s) for s in specs]

    fragile = walk_check(JitterCheck(EpisodeSpec(k=1.894, t=0.038), runs=3, first_seed=3), walk)
    assert 0 < fragile.walked_all_steps < 3  # some of these seeds fall (test_jitter.py)
    short = 3 - fragile.walked_all_steps
    assert check_caption(fragile) == (
        f"[k, t] = [1.894, 0.038] on 12 deg {fragile.summary()}: **{short} stopped short, "
        "this gait is near a fall**"
    )
    steady = walk_check(JitterCheck(EpisodeSpec(fixed_step_m=0.1, n_steps=2), runs=2), walk)
    assert check_caption(steady) == f"fixed step 0.1 m on 12 deg {steady.summary()}"
    falls = walk_check(JitterCheck(EpisodeSpec(fixed_step_m=0.6, n_steps=2), runs=2), walk)
    assert check_caption(falls).endswith(": **no run walked all the steps**")
