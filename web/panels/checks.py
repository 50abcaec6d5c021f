"""The gait's certification: the controls' gait walked in perturbed 10-step episodes
(``models.certification``) on the job runner, counting the runs that walk all 10 steps, with
a Wilson 95 % interval."""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Callable

from exogait.models.certification import (
    BATCH_PER_WORKER,
    CERTIFICATION_STEPS,
    Certification,
    CertificationCheck,
    certify,
)
from exogait.models.cost import DEFAULT_COST_FORM, CostWeights
from exogait.models.episode import EpisodeSpec
from exogait.web.background import TabWalk, failure_text
from exogait.web.panels.tab import Tab

log = logging.getLogger("exogait.web")

LIVE_RUNS = 20
"""Runs of the live view's certification: about 13 s on two idle cores, where the CLI's and the
REST API's 100 take a minute. 20 of 20 bounds the fraction that walks below by 84 % (Wilson):
enough to tell a gait that falls in one run of five; ``exogait certify`` for 95 of 100."""


def certification_caption(cert: Certification) -> str:
    """A walked certification in words: the gait, how many runs walked, how they were
    perturbed, and whether some stopped short."""
    gait = (
        f"fixed step {cert.fixed_step_m:g} m"
        if cert.fixed_step_m is not None
        else f"[k, t] = [{cert.k:g}, {cert.t:g}]"
    )
    if cert.walked == 0:
        verdict = f"; **no run walked all {cert.n_steps} steps**"
    elif cert.walked < cert.runs:
        verdict = f"; **{cert.runs - cert.walked} stopped short**"
    else:
        verdict = ""
    return (
        f"{gait} on {cert.slope_deg:g} deg: {cert.summary()} "
        f"({cert.perturbation.describe()}; seeds {cert.seeds[0]}-{cert.seeds[-1]}){verdict}"
    )


class ChecksPanel:
    """ "Certify" and its line. ``episode_spec()`` is the controls' episode; ``who()`` names
    the patient shown, whom a certification is walked for."""

    def __init__(
        self, tab: Tab, episode_spec: Callable[[], EpisodeSpec], who: Callable[[], str]
    ) -> None:
        self._tab, self._episode_spec, self._who = tab, episode_spec, who
        gui = tab.client.gui
        self.button = gui.add_button(
            "Certify",
            hint=f"Walk this gait in {LIVE_RUNS} perturbed {CERTIFICATION_STEPS}-step episodes "
            "(crutch placement 1 cm SD, slope +-2 deg, friction 0.7-0.9, patient mass +-10 %) "
            "and count those that walk all the steps: a learned gait can sit at the edge of a "
            "fall.",
        )
        self.text = gui.add_markdown("")
        self._lock = threading.Lock()
        self._checked: CertificationCheck | None = None  # the check shown or being walked
        self._outcome: Certification | Exception | None = None  # its result, once walked
        self._walked = 0  # runs walked so far of the check being walked
        self._checked_who = ""  # the patient it was walked for
        self.walk = TabWalk(self.button, "certification", self.show, tab.closed)
        self.button.on_click(tab.act(self._check))

    def _of_controls(self) -> CertificationCheck:
        """The certification of the controls' gait: 10 steps whatever their N, and the weights
        and cost form left out: they change the cost, not whether a run walks all the steps."""
        spec = dataclasses.replace(
            self._episode_spec(),
            n_steps=CERTIFICATION_STEPS,
            weights=CostWeights(),
            cost_form=DEFAULT_COST_FORM,
            record=False,
        )
        return CertificationCheck(spec, runs=LIVE_RUNS)

    def _check(self) -> None:
        """Certify the controls' gait on the job runner (``models.certification``); say how
        far it got while it walks, then how many runs walked all the steps."""
        try:
            check = self._of_controls()
        except ValueError as exc:
            self._tab.notify("Cannot certify", str(exc), error=True)
            return
        who = self._who()
        jobs = self._tab.ctx.jobs

        def prepare() -> None:
            with self._lock:
                self._checked, self._outcome, self._checked_who = check, None, who
                self._walked = 0
            self.show()

        def progress(walked: int, _runs: int) -> None:
            with self._lock:
                if self._checked is not check:  # another patient's since
                    return
                self._walked = walked
            self.show()

        def work() -> None:
            try:
                outcome: Certification | Exception = certify(
                    check, jobs.walk, batch=BATCH_PER_WORKER * jobs.workers, progress=progress
                )
            except Exception as exc:
                log.exception("certification failed")
                outcome = exc
            with self._lock:
                if self._checked is check:  # not another patient's since
                    self._outcome = outcome
            self.show()

        self.walk.start(prepare, work)

    def forget(self) -> None:
        """Another patient is shown: the certification shown, or being walked, is the other's."""
        with self._lock:
            self._checked = self._outcome = None
        self.show()

    def show(self) -> None:
        """The certification's line, from its state (written under the lock, so that a control
        change and a finishing walk cannot write their lines in the wrong order)."""
        with self._lock:
            check, outcome, who = self._checked, self._outcome, self._checked_who
            if check is None:
                text = (
                    "the last patient's certification is still walking; Certify comes back "
                    "when it ends"
                    if self.walk.walking
                    else ""
                )
            elif outcome is None:
                text = (
                    f"walking {check.runs} perturbed runs on the job runner… ({self._walked} done)"
                )
            elif isinstance(outcome, Exception):
                text = f"**The certification failed:** {failure_text(outcome)}"
            else:
                text = f"{who}: {certification_caption(outcome)}"
                try:
                    current = self._of_controls() == check
                except ValueError:  # the controls describe no episode (all weights zero)
                    current = False
                if not current:
                    text += ". **Certified for other settings**: certify again"
            self.text.content = text
