"""A gait's margin: its episode walked again with the crutch placements jittered, seed by seed.

Eq. (7) rates a gait by one noise-free episode, and PI^2 drives it to the shortest step that
still walks there: at the edge of a fall (README, "The learned gait sits at the edge of a
fall"). Walking the same episode with the pilot's crutch placements off by a few millimetres
(``EpisodeSpec.crutch_jitter_m``, seeds ``first_seed`` on) says how often it still walks all N
steps. ``exogait episode --runs`` and the live view's check both walk a ``JitterCheck``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from exogait.models.limits import MAX_CRUTCH_JITTER_M, MAX_SEED

if TYPE_CHECKING:  # MuJoCo loads with the episodes walked, not with the CLI's help
    from exogait.models.episode import EpisodeResult, EpisodeSpec

DEFAULT_RUNS = 8
"""Runs of the live view's check: enough to tell a gait that falls in one run of two from one
that walks them all, in a few seconds on two cores."""
DEFAULT_JITTER_M = 0.002
"""The live view's jitter, m (SD): 2 mm, already enough to make the learned gaits of the README's
table fall in 4 to 8 runs of 8, where the documented gait walks every one."""
MAX_RUNS = 100
"""Most runs of one check: enough to tell 1 in 20 from 1 in 10 falling; more belongs in a
script."""


@dataclass(frozen=True)
class JitterCheck:
    """``runs`` episodes of ``base``, the crutches jittered by ``jitter_m`` (SD), seeded
    ``first_seed`` to ``first_seed + runs - 1``; no motion is recorded."""

    base: EpisodeSpec
    runs: int = DEFAULT_RUNS
    jitter_m: float = DEFAULT_JITTER_M
    first_seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, int):
            raise ValueError(f"runs must be an integer, got {self.runs!r}")
        if not 1 <= self.runs <= MAX_RUNS:
            raise ValueError(f"runs must be in [1, {MAX_RUNS}], got {self.runs}")
        if not 0.0 < self.jitter_m <= MAX_CRUTCH_JITTER_M:  # NaN fails too
            raise ValueError(
                f"jitter_m must be in (0, {MAX_CRUTCH_JITTER_M}] m: without jitter every run "
                f"walks the same episode; got {self.jitter_m}"
            )
        if isinstance(self.first_seed, bool) or not isinstance(self.first_seed, int):
            raise ValueError(f"first_seed must be an integer, got {self.first_seed!r}")
        if not 0 <= self.first_seed <= MAX_SEED - self.runs + 1:
            raise ValueError(
                f"first_seed must be in [0, {MAX_SEED - self.runs + 1}] for {self.runs} runs "
                f"(one seed each, from it up to at most {MAX_SEED}), got {self.first_seed}"
            )

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.runs)

    def specs(self) -> list[EpisodeSpec]:
        """The episodes to walk, in the order of ``seeds``."""
        return [
            dataclasses.replace(self.base, seed=s, crutch_jitter_m=self.jitter_m, record=False)
            for s in self.seeds
        ]


@dataclass(frozen=True)
class JitterOutcome:
    """The walked runs of a check, in the order of its seeds."""

    check: JitterCheck
    results: tuple[EpisodeResult, ...]

    @property
    def walked_all_steps(self) -> int:
        """How many runs walked all N steps."""
        return sum(r.m == self.check.base.n_steps for r in self.results)

    def summary(self) -> str:
        c = self.check
        return (
            f"walked all {c.base.n_steps} steps in {self.walked_all_steps} of {c.runs} runs "
            f"(crutch jitter {c.jitter_m:g} m SD, seeds {c.seeds[0]}-{c.seeds[-1]})"
        )


def walk_check(
    check: JitterCheck, walk: Callable[[list[EpisodeSpec]], list[EpisodeResult]]
) -> JitterOutcome:
    """Walk every run of ``check`` with ``walk`` (an ``EpisodePool``'s or the job runner's)."""
    return JitterOutcome(check, tuple(walk(check.specs())))
