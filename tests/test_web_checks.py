"""The certification's line (``web.panels.checks``)."""

from __future__ import annotations

import pytest

from exogait.models.certification import CertificationCheck, certify
from exogait.models.episode import EpisodeResult, EpisodeSpec, run_episode
from exogait.models.perturbation import Perturbation
from exogait.web.panels.checks import certification_caption


def walk(specs: list[EpisodeSpec]) -> list[EpisodeResult]:
    return [run_episode(s) for s in specs]


@pytest.mark.slow
def test_the_line_says_how_many_stopped_short() -> None:
    # A 0.16 m step on 12 degrees: some of seeds 3-5 fall under 2 mm of crutch jitter
    # (test_certification.py).
    jitter = Perturbation.crutch_only(0.002)
    fragile = certify(CertificationCheck(EpisodeSpec(k=1.53, t=0.14, n_steps=6), runs=3,
                                         perturbation=jitter, first_seed=3), walk)  # fmt: skip
    assert 0 < fragile.walked < 3
    assert certification_caption(fragile) == (
        f"[k, t] = [1.53, 0.14] on 12 deg: {fragile.summary()} (crutch jitter 0.002 m SD; "
        f"seeds 3-5); **{3 - fragile.walked} stopped short**"
    )


def test_the_line_names_the_gait_and_the_perturbation() -> None:
    steady = certify(CertificationCheck(EpisodeSpec(fixed_step_m=0.1, n_steps=2), runs=2), walk)
    assert certification_caption(steady) == (
        "fixed step 0.1 m on 12 deg: 2 of 2 walked 2 of 2, 95 % interval 34.2-100.0 % (crutch "
        "jitter 0.01 m SD, slope error +-2 deg, friction 0.7-0.9, mass +-10 %; seeds 0-1)"
    )
    falls = certify(CertificationCheck(EpisodeSpec(fixed_step_m=0.6, n_steps=2), runs=2), walk)
    assert certification_caption(falls).endswith("; **no run walked all 2 steps**")
