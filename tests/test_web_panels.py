"""The live view's panels on a real viser GUI without a browser (``web.panels``): the episode
and the learning job the controls describe, made through ``sessions.requests``."""

from __future__ import annotations

import contextlib
import io
import re
from collections.abc import Iterator
from datetime import UTC, datetime
from types import SimpleNamespace
from typing import Any

import pytest
import viser

from exogait.models.cost import CostWeights
from exogait.models.episode import EpisodeSpec
from exogait.models.learning import LearnSpec
from exogait.models.patient import Patient
from exogait.sessions.requests import EpisodeParams
from exogait.web.panels.checks import ChecksPanel
from exogait.web.panels.gait import GaitPanel
from exogait.web.panels.learning import LearningPanel
from exogait.web.panels.tab import Tab


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture
def tab(server: viser.ViserServer) -> Tab:
    """A tab whose client is the server's own GUI (no browser), never opened: a control set
    here acts on nothing, as before a tab's panels are all built."""
    client: Any = SimpleNamespace(gui=server.gui, atomic=server.atomic,
                                  add_notification=lambda *a, **k: None)  # fmt: skip
    ctx: Any = SimpleNamespace(jobs=SimpleNamespace(stopping=False), db=None)
    return Tab(ctx, client, SimpleNamespace(name="ana"), signin_id=1)


def test_the_gait_controls_describe_the_episode_the_page_walked(tab: Tab) -> None:
    """The spec made through ``EpisodeParams`` is the one the page made itself before: the
    same bit for bit (recorded, for playback)."""
    heavy = Patient(90.0, 1.8)
    gait = GaitPanel(tab, lambda: heavy, on_change=lambda: pytest.fail("not opened"))
    assert gait.episode_spec() == EpisodeSpec(
        k=1.53, t=0.07, slope_deg=12.0, n_steps=6, fixed_step_m=None, patient=heavy,
        weights=CostWeights(), cost_form="per_metre", record=True,
    )  # fmt: skip
    gait.fixed.value, gait.n_steps.value = True, 20  # the page walks more steps than the API
    spec = gait.episode_spec()
    assert spec.fixed_step_m == 0.15 and spec.n_steps == 20 and spec.record
    gait.w1.value = gait.w2.value = gait.w3.value = gait.w4.value = 0.0
    with pytest.raises(ValueError) as zero:
        gait.episode_spec()
    assert str(zero.value) == "weights w1, w2, w3, w4 must not all be zero"  # "Cannot walk: ..."
    gait.w4.value = 0.5
    gait.cost.value = "eq. (7), normalised"  # eq. (7) has no joint-work term: w4 is left out
    with pytest.raises(ValueError) as zero:
        gait.episode_spec()
    assert str(zero.value) == "weights w1, w2, w3, w4 must not all be zero"
    gait.w1.value = 0.5
    assert gait.episode_spec().weights == CostWeights(0.5, 0.0, 0.0, 0.0)
    assert gait.episode_spec().cost_form == "normalised"
    gait.w2.value = 1.0
    gait.k.value = 5.0  # typed in the box beside the slider: the slider's words come first
    with pytest.raises(ValueError, match=re.escape("k must be in [0.5, 3], got 5")):
        gait.episode_spec()
    with pytest.raises(ValueError, match=re.escape("k must be in [0.5, 3], got 5")):
        gait.kt()


def test_a_profile_put_on_the_gait_controls_says_what_it_could_not_show(tab: Tab) -> None:
    gait = GaitPanel(tab, Patient, on_change=lambda: pytest.fail("not opened"))
    # saved before the per-metre cost: eq. (7)'s weights (w4 = 0), no cost form in its gait
    profile: Any = SimpleNamespace(k=1.7, t=0.05, slope_deg=6.0, weights=[2.0, 1.0, 1.0, 0.0],
                                   gait={"n_steps": 25, "fixed_step_m": None},
                                   created_at=datetime(2026, 1, 2, tzinfo=UTC))  # fmt: skip
    shown = gait.put(profile)
    assert shown.notes == ("weights scaled to the sliders (same ratios)", "steps N 25 shown as 20")
    assert (gait.k.value, gait.slope.value, gait.n_steps.value, gait.w1.value) == (1.7, 6, 20, 1)
    assert gait.w2.value == 0.5 and not gait.fixed.value and shown.still_shown()
    assert gait.cost_form == "normalised" and gait.w4.value == 0.0 and gait.w4.disabled
    gait.slope.value = 7.0
    assert not shown.still_shown()  # "The controls have moved from it"
    gait.put_kt((2.0, 0.1))
    assert gait.kt() == (2.0, 0.1)


def test_the_learning_panel_makes_the_job_the_page_made(tab: Tab) -> None:
    """The spec made through ``LearnParams`` is the page's own of before, and the typed
    settings are refused in the page's words first."""
    panel = LearningPanel(tab, lambda: None, EpisodeParams, play=print, saved=print,
                          updated=print)  # fmt: skip
    row: Any = SimpleNamespace(body=lambda: Patient(60.0, 1.6))
    gait = EpisodeParams(k=1.6, t=0.1, slope_deg=6.0, n_steps=4)
    panel.n_rollouts.value, panel.n_updates.value = "3", "7"
    panel.sigma_k.value, panel.lam.value = "0,2", "0.5"  # a decimal comma
    assert panel.learn_spec(row, gait) == LearnSpec(
        k0=1.6, t0=0.1, slope_deg=6.0, n_steps=4, n_rollouts=3, n_updates=7,
        sigma=(0.2, 0.09), lam=0.5, weights=CostWeights(), patient=Patient(60.0, 1.6),
        robust_runs=4, certify_runs=100,  # the request's defaults: robust, certified
    )  # fmt: skip
    panel.robust_runs.value, panel.certify_runs.value = "1", "0"
    plain = panel.learn_spec(row, gait)
    assert (plain.robust_runs, plain.certify_runs) == (1, 0)
    for box, typed, words in (
        (panel.lam, "0", "lambda must be in (0, 10], got 0"),
        (panel.n_rollouts, "1", "rollouts K must be in [2, 10], got 1"),
        (panel.n_updates, "2.0", "updates must be a whole number, got 2.0"),
        (panel.sigma_t, "x", "sigma t (m): 'x' is not a number"),
        (panel.robust_runs, "0", "robust runs M must be in [1, 16], got 0"),
        (panel.certify_runs, "101", "certify runs must be in [0, 100], got 101"),
    ):
        before, box.value = box.value, typed
        with pytest.raises(ValueError, match=re.escape(words)):
            panel.learn_spec(row, gait)
        box.value = before
    panel.sigma_k.value = panel.sigma_t.value = "0"
    with pytest.raises(ValueError, match=re.escape("sigma must not be all zero")):
        panel.learn_spec(row, gait)
    words = "a learning job walks at most 12 steps per episode; set steps N to 12 or fewer"
    with pytest.raises(ValueError, match=re.escape(words)):
        panel.learn_spec(row, EpisodeParams(n_steps=13))


@pytest.mark.parametrize(
    "label", ["per metre walked", "eq. (7), normalised", "eq. (7), paper's units"]
)
def test_a_certification_is_made_from_the_controls_in_any_cost(tab: Tab, label: str) -> None:
    """The check walks the controls' gait whatever its cost (which does not change whether a
    run walks): 10 steps, perturbed, the gait and slope of the sliders."""
    gait = GaitPanel(tab, Patient, on_change=lambda: pytest.fail("not opened"))
    gait.cost.value = label
    checks = ChecksPanel(tab, gait.episode_spec, lambda: "demo")
    check = checks._of_controls()
    assert (check.base.k, check.base.t, check.base.slope_deg) == (1.53, 0.07, 12.0)
    assert check.base.n_steps == 10 and not check.base.record and check.runs == 20
