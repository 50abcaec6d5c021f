"""Certification (``models/certification.py``): the Wilson interval against known values, a
check's runs as the single perturbed episodes of their seeds, counted, and the checks that
could not walk as asked refused."""

from __future__ import annotations

import re

import pytest

from exogait.models.certification import (
    CERTIFICATION_STEPS,
    DEFAULT_RUNS,
    MAX_RUNS,
    CertificationCheck,
    certify,
    walk_runs,
    wilson_interval,
)
from exogait.models.episode import EpisodeResult, EpisodeSpec, run_episode
from exogait.models.patient import Patient
from exogait.models.perturbation import Perturbation, perturbed


def walk(specs: list[EpisodeSpec]) -> list[EpisodeResult]:
    return [run_episode(s) for s in specs]


@pytest.mark.parametrize(
    ("walked", "runs", "low", "high"),
    [  # Wilson (1927) score intervals, z = 1.959964, as tabulated (e.g. Newcombe 1998)
        (95, 100, 0.8883, 0.9785),
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (20, 20, 0.8389, 1.0),
        (1, 10, 0.0179, 0.4042),
        (50, 100, 0.4038, 0.5962),
        (81, 263, 0.2553, 0.3662),  # Newcombe's example
    ],
)
def test_the_wilson_interval_has_the_known_values(
    walked: int, runs: int, low: float, high: float
) -> None:
    interval = wilson_interval(walked, runs)
    assert interval == pytest.approx((low, high), abs=6e-5)
    # Symmetric: the interval of the runs that fell is the mirror of the one that walked.
    other = wilson_interval(runs - walked, runs)
    assert (1 - other[1], 1 - other[0]) == pytest.approx(interval, abs=1e-12)


def test_the_interval_ends_at_0_and_1_exactly_and_refuses_counts_it_cannot_have() -> None:
    assert wilson_interval(0, 7)[0] == 0.0 and wilson_interval(7, 7)[1] == 1.0
    for walked, runs in ((0, 0), (3, 2), (-1, 5), (True, 5), (1.0, 5)):
        with pytest.raises(ValueError):
            wilson_interval(walked, runs)  # type: ignore[arg-type]


def test_the_default_check_is_the_issues() -> None:
    check = CertificationCheck()
    assert check.base.n_steps == CERTIFICATION_STEPS == 10
    assert (check.base.k, check.base.t, check.base.slope_deg) == (1.53, 0.07, 12.0)
    assert check.runs == DEFAULT_RUNS == 100 and check.perturbation == Perturbation()
    assert list(check.seeds) == list(range(100))


def test_a_check_walks_one_perturbed_episode_per_seed_and_counts_those_that_walk() -> None:
    base = EpisodeSpec(n_steps=2, slope_deg=6.0)
    check = CertificationCheck(base, runs=3, first_seed=4)
    specs = check.specs()
    assert specs == [perturbed(base, Perturbation(), s) for s in (4, 5, 6)]
    said: list[tuple[int, int]] = []
    runs = walk_runs(check, walk, batch=2, progress=lambda done, of: said.append((done, of)))
    assert said == [(2, 3), (3, 3)]
    assert [r.metrics() for r in runs.results] == [r.metrics() for r in walk(specs)]
    walked = sum(r.m == 2 for r in runs.results)
    assert runs.walked_all_steps == walked
    cert = certify(check, walk)  # all at once: the same runs
    assert cert == runs.certification
    assert (cert.walked, cert.runs, cert.n_steps, cert.seeds) == (walked, 3, 2, range(4, 7))
    assert cert.interval == wilson_interval(walked, 3)
    assert cert.summary().startswith(f"{walked} of 3 walked 2 of 2, 95 % interval ")
    assert cert.as_dict() == {
        "walked": walked,
        "runs": 3,
        "interval": list(cert.interval),
        "n_steps": 2,
        "k": 1.53,
        "t": 0.07,
        "fixed_step_m": None,
        "slope_deg": 6.0,
        "perturbation": {
            "crutch_sd_m": 0.01,
            "slope_error_deg": 2.0,
            "friction_range": [0.7, 0.9],
            "mass_error": 0.1,
        },
        "seeds": {"first": 4, "last": 6},
    }


def test_the_baseline_is_certified_by_its_fixed_step_not_by_k_and_t() -> None:
    check = CertificationCheck(EpisodeSpec(fixed_step_m=0.1, n_steps=1), runs=1)
    cert = certify(check, walk)
    assert (cert.k, cert.t, cert.fixed_step_m) == (None, None, 0.1)


def test_a_gait_that_falls_is_not_certified() -> None:
    check = CertificationCheck(EpisodeSpec(fixed_step_m=0.6, n_steps=2), runs=2)
    cert = certify(check, walk)
    assert cert.walked == 0 and cert.interval == pytest.approx((0.0, 0.6576), abs=1e-4)
    assert cert.summary() == "0 of 2 walked 2 of 2, 95 % interval 0.0-65.8 %"


@pytest.mark.slow
def test_crutch_jitter_alone_is_the_single_jittered_episode_of_each_seed() -> None:
    # A 0.16 m step on 12 degrees, just past the longest that walks there: with 2 mm of
    # jitter some of seeds 3-5 fall and some walk, so the count is not all or nothing.
    base = EpisodeSpec(k=1.53, t=0.14, n_steps=6)
    check = CertificationCheck(base, runs=3, perturbation=Perturbation.crutch_only(0.002),
                               first_seed=3)  # fmt: skip
    runs = walk_runs(check, walk)
    singles = [run_episode(EpisodeSpec(k=1.53, t=0.14, n_steps=6, seed=s,
                                       crutch_jitter_m=0.002, record=False))
               for s in (3, 4, 5)]  # fmt: skip
    assert [r.metrics() for r in runs.results] == [r.metrics() for r in singles]
    walked = sum(r.m == 6 for r in singles)
    assert 0 < walked < 3  # as the comment above says: the count is not all or nothing
    assert runs.walked_all_steps == walked
    assert runs.summary() == (
        f"walked all 6 steps in {walked} of 3 runs (crutch jitter 0.002 m SD, seeds 3-5)"
    )


@pytest.mark.parametrize(
    ("fields", "says"),
    [
        ({"runs": 0}, "runs must be in [1, 100], got 0"),
        ({"runs": MAX_RUNS + 1}, "runs must be in"),
        ({"runs": 2.0}, "runs must be an integer"),
        ({"runs": True}, "runs must be an integer"),
        ({"perturbation": Perturbation(0.0, 0.0, None, 0.0)}, "perturbation perturbs nothing"),
        ({"perturbation": Perturbation.crutch_only(0.0)}, "perturbation perturbs nothing"),
        ({"first_seed": -1}, "first_seed must be in"),
        (
            {"first_seed": 2**31 - 2, "runs": 3},
            "first_seed must be in [0, 2147483645] for 3 runs (one seed each, from it up to at "
            "most 2147483647), got 2147483646",
        ),
        ({"base": EpisodeSpec(patient=Patient(mass_kg=145.0))}, "mass_error must keep"),
    ],
)
def test_a_check_that_could_not_walk_as_asked_is_refused(fields: dict, says: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(says)):
        CertificationCheck(**{"base": EpisodeSpec(), **fields})


def test_batches_must_be_whole() -> None:
    check = CertificationCheck(EpisodeSpec(n_steps=1), runs=1)
    for batch in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="^batch must be an integer >= 1"):
            walk_runs(check, walk, batch=batch)  # type: ignore[arg-type]
    assert certify(check, walk, batch=5).runs == 1  # a batch larger than the check is all of it
