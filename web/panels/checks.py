"""The gait's margin: the controls' gait walked again with the crutches planted off
(``models.jitter``), on the job runner, counting the runs that walk all N steps."""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Callable

from exogait.models.cost import CostWeights
from exogait.models.episode import EpisodeSpec
from exogait.models.jitter import (
    DEFAULT_JITTER_M,
    DEFAULT_RUNS,
    JitterCheck,
    JitterOutcome,
    walk_check,
)
from exogait.web.background import TabWalk, failure_text
from exogait.web.panels.tab import Tab

log = logging.getLogger("exogait.web")


def check_caption(outcome: JitterOutcome) -> str:
    """A walked check in words: the gait, its runs, and whether it is near a fall."""
    spec = outcome.check.base
    gait = (
        f"fixed step {spec.fixed_step_m:g} m"
        if spec.fixed_step_m is not None
        else f"[k, t] = [{spec.k:g}, {spec.t:g}]"
    )
    walked, runs = outcome.walked_all_steps, outcome.check.runs
    if walked == 0:
        verdict = ": **no run walked all the steps**"
    elif walked < runs:
        verdict = f": **{runs - walked} stopped short, this gait is near a fall**"
    else:
        verdict = ""
    return f"{gait} on {spec.slope_deg:g} deg {outcome.summary()}{verdict}"


class ChecksPanel:
    """ "Check with crutch jitter" and its line. ``episode_spec()`` is the controls' episode;
    ``who()`` names the patient shown, whom a check is walked for."""

    def __init__(
        self, tab: Tab, episode_spec: Callable[[], EpisodeSpec], who: Callable[[], str]
    ) -> None:
        self._tab, self._episode_spec, self._who = tab, episode_spec, who
        gui = tab.client.gui
        self.button = gui.add_button(
            "Check with crutch jitter",
            hint=f"Walk this gait {DEFAULT_RUNS} more times with the crutches planted "
            f"{1000 * DEFAULT_JITTER_M:g} mm (SD) off, and count the runs that walk all N "
            "steps: a learned gait can sit at the edge of a fall.",
        )
        self.text = gui.add_markdown("")
        self._lock = threading.Lock()
        self._checked: JitterCheck | None = None  # the check shown or being walked
        self._outcome: JitterOutcome | Exception | None = None  # its result, once walked
        self._checked_who = ""  # the patient it was walked for
        self.walk = TabWalk(self.button, "jitter-check", self.show, tab.closed)
        self.button.on_click(tab.act(self._check))

    def _of_controls(self) -> JitterCheck:
        """The jitter check of the controls' gait. The weights are left out: they change the
        cost, not whether a run walks all N steps."""
        return JitterCheck(dataclasses.replace(self._episode_spec(), weights=CostWeights()))

    def _check(self) -> None:
        """Walk the controls' gait ``DEFAULT_RUNS`` times with jittered crutch placements on
        the job runner (``models.jitter``); say in how many runs it walked all N steps."""
        try:
            check = self._of_controls()
        except ValueError as exc:
            self._tab.notify("Cannot check", str(exc), error=True)
            return
        who = self._who()

        def prepare() -> None:
            with self._lock:
                self._checked, self._outcome, self._checked_who = check, None, who
            self.show()

        def work() -> None:
            try:
                outcome: JitterOutcome | Exception = walk_check(check, self._tab.ctx.jobs.walk)
            except Exception as exc:
                log.exception("jitter check failed")
                outcome = exc
            with self._lock:
                if self._checked is check:  # not another patient's since
                    self._outcome = outcome
            self.show()

        self.walk.start(prepare, work)

    def forget(self) -> None:
        """Another patient is shown: the check shown, or being walked, is the other's."""
        with self._lock:
            self._checked = self._outcome = None
        self.show()

    def show(self) -> None:
        """The check's line, from its state (written under the lock, so that a control
        change and a finishing check cannot write their lines in the wrong order)."""
        with self._lock:
            check, outcome, who = self._checked, self._outcome, self._checked_who
            if check is None:
                text = (
                    "the last patient's check is still walking; Check comes back when it ends"
                    if self.walk.walking
                    else ""
                )
            elif outcome is None:
                text = f"walking {check.runs} runs on the job runner…"
            elif isinstance(outcome, Exception):
                text = f"**The check failed:** {failure_text(outcome)}"
            else:
                text = f"{who}: {check_caption(outcome)}"
                try:
                    current = self._of_controls() == check
                except ValueError:  # the controls describe no episode (all weights zero)
                    current = False
                if not current:
                    text += ". **Checked for other settings**: check again"
            self.text.content = text
