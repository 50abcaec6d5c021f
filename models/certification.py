"""Certification: how often a gait walks all its steps in perturbed episodes, with a Wilson
interval.

Eq. (7) rates a gait by one noise-free episode, and PI^2 drives it to the shortest step that
still walks there: at the edge of a fall (docs/learning.md). A ``CertificationCheck`` walks
the planned episode ``runs`` times, each in a world drawn by ``perturbation.perturbed`` for
its seed (``first_seed`` on), and ``certify`` counts the runs that walked all N steps (10 by
default): issue 24's certification is X of R perturbed 10-step episodes walking 10 of 10.
``exogait certify``, ``POST /api/v1/certifications`` and the live view's Certify walk one;
``exogait episode --runs`` walks one whose perturbation is the crutch jitter alone
(``Perturbation.crutch_only``) and prints each run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from exogait.models.limits import MAX_SEED
from exogait.models.perturbation import Perturbation, perturbed

if TYPE_CHECKING:  # MuJoCo loads with the episodes walked, not with the CLI's help
    from exogait.models.episode import EpisodeResult, EpisodeSpec

CERTIFICATION_STEPS = 10
"""Steps N of a certification's episodes: the paper's Table 3 and issue 24 count 10 of 10."""
DEFAULT_RUNS = 100
"""Runs of a certification unless asked otherwise: 95 of 100 is the issue's bar."""
MAX_RUNS = 100
"""Most runs of one check: enough to tell 1 in 20 from 1 in 10 falling (Wilson intervals of
95 and 90 of 100 are 88.8-97.8 % and 82.6-94.5 %); about 50 s on two cores. More belongs in a
script."""
BATCH_PER_WORKER = 4
"""Runs a long check walks per worker between two progress reports (``walk_runs``'s batch):
one every few seconds, and little time lost waiting for a batch's last run."""
Z_95 = 1.959964
"""The standard normal's 97.5 % quantile: a two-sided 95 % interval."""

Walk = Callable[[list["EpisodeSpec"]], list["EpisodeResult"]]
"""Walks a batch of episodes, the results in the order of the specs (an ``EpisodePool``'s or
the job queue's ``walk``)."""


def wilson_interval(walked: int, runs: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a proportion ``walked`` / ``runs`` (fractions).

    With p = walked / n and n = runs:

        centre = (p + z^2 / (2n)) / (1 + z^2 / n)
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / (4 n^2))
        interval = (centre - half, centre + half)

    Unlike the normal approximation p +- z sqrt(p (1 - p) / n), it stays within [0, 1] and
    is not empty at 0 or n of n: 10 of 10 gives (0.722, 1). z = 1.959964: a 95 % interval.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    if isinstance(walked, bool) or not isinstance(walked, int) or not 0 <= walked <= runs:
        raise ValueError(f"walked must be an integer in [0, {runs}], got {walked!r}")
    n, p, z2 = runs, walked / runs, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # At 0 (n) of n the low (high) end is 0 (1) exactly; rounding would miss it by a hair.
    low = 0.0 if walked == 0 else centre - half
    high = 1.0 if walked == runs else centre + half
    return low, high


def _certification_base() -> EpisodeSpec:
    from exogait.models.episode import EpisodeSpec

    return EpisodeSpec(n_steps=CERTIFICATION_STEPS)


@dataclass(frozen=True)
class CertificationCheck:
    """``runs`` episodes of ``base`` (the planned episode: by default the documented gait on
    12 degrees, 10 steps), each perturbed by ``perturbation`` for one of the seeds
    ``first_seed`` to ``first_seed + runs - 1``; no motion is recorded."""

    base: EpisodeSpec = field(default_factory=_certification_base)
    runs: int = DEFAULT_RUNS
    perturbation: Perturbation = field(default_factory=Perturbation)
    first_seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, int):
            raise ValueError(f"runs must be an integer, got {self.runs!r}")
        if not 1 <= self.runs <= MAX_RUNS:
            raise ValueError(f"runs must be in [1, {MAX_RUNS}], got {self.runs}")
        if isinstance(self.first_seed, bool) or not isinstance(self.first_seed, int):
            raise ValueError(f"first_seed must be an integer, got {self.first_seed!r}")
        if not 0 <= self.first_seed <= MAX_SEED - self.runs + 1:
            raise ValueError(
                f"first_seed must be in [0, {MAX_SEED - self.runs + 1}] for {self.runs} runs "
                f"(one seed each, from it up to at most {MAX_SEED}), got {self.first_seed}"
            )
        if self.perturbation.perturbs_nothing:
            raise ValueError("perturbation perturbs nothing: every run would walk the same episode")
        self.perturbation.check_base(self.base)

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.runs)

    def specs(self) -> list[EpisodeSpec]:
        """The episodes to walk, in the order of ``seeds``."""
        return [perturbed(self.base, self.perturbation, s) for s in self.seeds]


@dataclass(frozen=True)
class Certification:
    """A walked check: ``walked`` of ``runs`` perturbed episodes walked all ``n_steps``
    steps; ``interval`` is the Wilson 95 % interval of that fraction (low, high), the rest
    says what was walked. ``k`` and ``t`` are None for the fixed-step baseline
    (``fixed_step_m``); ``slope_deg`` is the planned slope."""

    walked: int
    runs: int
    interval: tuple[float, float]
    perturbation: Perturbation
    seeds: range
    n_steps: int
    k: float | None
    t: float | None
    fixed_step_m: float | None
    slope_deg: float

    def summary(self) -> str:
        """ "95 of 100 walked 10 of 10, 95 % interval 88.8-97.8 %"."""
        low, high = self.interval
        return (
            f"{self.walked} of {self.runs} walked {self.n_steps} of {self.n_steps}, "
            f"95 % interval {100 * low:.1f}-{100 * high:.1f} %"
        )

    def as_dict(self) -> dict[str, Any]:
        """The certification as JSON fields (``interval`` a list of two fractions, ``seeds``
        the first and the last)."""
        return {
            "walked": self.walked,
            "runs": self.runs,
            "interval": list(self.interval),
            "n_steps": self.n_steps,
            "k": self.k,
            "t": self.t,
            "fixed_step_m": self.fixed_step_m,
            "slope_deg": self.slope_deg,
            "perturbation": self.perturbation.as_dict(),
            "seeds": {"first": self.seeds[0], "last": self.seeds[-1]},
        }


@dataclass(frozen=True)
class CheckRuns:
    """The walked runs of a check, in the order of its seeds."""

    check: CertificationCheck
    results: tuple[EpisodeResult, ...]

    @property
    def walked_all_steps(self) -> int:
        """How many runs walked all N steps."""
        return sum(r.m == self.check.base.n_steps for r in self.results)

    @property
    def certification(self) -> Certification:
        c, base = self.check, self.check.base
        baseline = base.fixed_step_m is not None
        return Certification(
            walked=self.walked_all_steps,
            runs=c.runs,
            interval=wilson_interval(self.walked_all_steps, c.runs),
            perturbation=c.perturbation,
            seeds=c.seeds,
            n_steps=base.n_steps,
            k=None if baseline else base.k,
            t=None if baseline else base.t,
            fixed_step_m=base.fixed_step_m,
            slope_deg=base.slope_deg,
        )

    def summary(self) -> str:
        c = self.check
        return (
            f"walked all {c.base.n_steps} steps in {self.walked_all_steps} of {c.runs} runs "
            f"({c.perturbation.describe()}, seeds {c.seeds[0]}-{c.seeds[-1]})"
        )


def walk_runs(
    check: CertificationCheck,
    walk: Walk,
    *,
    batch: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> CheckRuns:
    """Walk every run of ``check`` with ``walk``, ``batch`` runs at a time (all at once if
    None), calling ``progress(walked, runs)`` after each batch: a long check can say how far
    it got. The results do not depend on the batches."""
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
    specs = check.specs()
    size = batch or len(specs)
    results: list[EpisodeResult] = []
    for start in range(0, len(specs), size):
        results.extend(walk(specs[start : start + size]))
        if progress is not None:
            progress(len(results), len(specs))
    return CheckRuns(check, tuple(results))


def certify(
    check: CertificationCheck,
    walk: Walk,
    *,
    batch: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Certification:
    """Walk ``check`` with ``walk`` (``walk_runs``) and count the runs that walked all N
    steps, with their Wilson 95 % interval."""
    return walk_runs(check, walk, batch=batch, progress=progress).certification
