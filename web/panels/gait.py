"""The gait controls: [k, t] of eq. (1) or the fixed-step baseline, the slope, steps N, the
cost (per metre walked, or eq. (7)) and its weights. Together they are the episode the tab
walks, made as the REST API makes one: an ``EpisodeParams`` request turned into a spec by
``sessions.requests``."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from viser._messages import GuiUpdateMessage

from exogait.models.cost import DEFAULT_COST_FORM, CostForm, CostWeights
from exogait.models.episode import EpisodeSpec
from exogait.models.gait import DOCUMENTED_GAIT, MAX_SLOPE_DEG
from exogait.models.limits import MAX_VIEWED_STEPS
from exogait.models.patient import Patient
from exogait.models.pi2 import DEFAULT_KT_HIGH, DEFAULT_KT_LOW
from exogait.sessions.requests import EpisodeParams, Weights, episode_spec
from exogait.sessions.tables import Profile
from exogait.web.panels.controls import Shown, ranged, requested, slider_value
from exogait.web.panels.tab import Tab

log = logging.getLogger("exogait.web")

SEND_BACK_QUIET_S = 0.5
"""How long the episode controls must have been left alone before their values are sent back
to the browser, s: well beyond viser's client throttle (50 ms, later while the page is busy
drawing), so that no change of the browser's is still on its way: the value sent back would
be an older one, and the slider would jump back."""


COST_LABELS: dict[str, str] = {
    "per_metre": "per metre walked",
    "normalised": "eq. (7), normalised",
    "paper": "eq. (7), paper's units",
}
"""The cost forms as the dropdown names them."""
WEIGHT_HINTS = (
    "weight of each step not walked",
    "crutch impulse per metre (eq. 7: mean crutch load)",
    "variance of the trunk's pitch",
    "the motors' positive work per metre (the per-metre cost only)",
)
FORM_OF_LABEL: dict[str, CostForm] = {label: form for form, label in COST_LABELS.items()}  # type: ignore[misc]


class GaitPanel:
    """The episode controls; each change the browser makes calls ``on_change`` (the tab
    walks the episode again), except while a saved profile is being put on them."""

    def __init__(self, tab: Tab, body: Callable[[], Patient], on_change: Callable[[], None]):
        self._tab, self._body, self._on_change = tab, body, on_change
        gui = tab.client.gui
        k, t = DOCUMENTED_GAIT
        self.k = gui.add_slider("k", DEFAULT_KT_LOW[0], DEFAULT_KT_HIGH[0], 0.01, k)
        self.t = gui.add_slider("t (m)", DEFAULT_KT_LOW[1], DEFAULT_KT_HIGH[1], 0.005, t)
        self.slope = gui.add_slider("slope (deg)", 0.0, MAX_SLOPE_DEG, 0.5, 12.0)
        self.n_steps = gui.add_slider("steps N", 1, MAX_VIEWED_STEPS, 1, 6)
        self.cost = gui.add_dropdown(
            "cost", tuple(COST_LABELS.values()), initial_value=COST_LABELS[DEFAULT_COST_FORM],
            hint="per metre: what each metre walked costs the arms, the trunk and the motors; "
            "eq. (7): the paper's average per step",
        )  # fmt: skip
        w = CostWeights()
        self.w1 = gui.add_slider("w1 falls", 0.0, 1.0, 0.01, w.w1, hint=WEIGHT_HINTS[0])
        self.w2 = gui.add_slider("w2 crutches", 0.0, 1.0, 0.01, w.w2, hint=WEIGHT_HINTS[1])
        self.w3 = gui.add_slider("w3 trunk sway", 0.0, 1.0, 0.01, w.w3, hint=WEIGHT_HINTS[2])
        self.w4 = gui.add_slider("w4 joint work", 0.0, 1.0, 0.01, w.w4, hint=WEIGHT_HINTS[3])
        self.fixed = gui.add_checkbox("fixed-step baseline", False)
        self.fixed_m = gui.add_slider("fixed step (m)", 0.05, 0.6, 0.01, 0.15)
        self._loading = False  # a profile being put on the controls walks once, after all
        for control in self.controls():
            control.on_update(tab.act(self._changed))

    def controls(self) -> tuple[Any, ...]:
        """The controls an episode is walked from: each change walks it again."""
        return (self.k, self.t, self.slope, self.n_steps, self.cost, self.w1, self.w2, self.w3,
                self.w4, self.fixed, self.fixed_m)  # fmt: skip

    def _sync_w4(self) -> None:
        # eq. (7) has no joint-work term: its slider has nothing to weigh
        self.w4.disabled = self.cost_form != "per_metre"

    def _changed(self) -> None:
        self._sync_w4()
        if not self._loading:
            self._on_change()

    # -- the episode -------------------------------------------------------------------------

    @property
    def cost_form(self) -> CostForm:
        """The cost the dropdown names."""
        return FORM_OF_LABEL[self.cost.value]

    def weights(self) -> Weights:
        per_metre = self.cost_form == "per_metre"
        return requested(Weights, w1=slider_value(self.w1), w2=slider_value(self.w2),
                         w3=slider_value(self.w3),
                         w4=slider_value(self.w4) if per_metre else None)  # fmt: skip

    def params(self) -> EpisodeParams:
        """The request the controls make (``ValueError`` if a slider is out of range, or the
        weights are all zero)."""
        return requested(
            EpisodeParams,
            k=slider_value(self.k),
            t=slider_value(self.t),
            slope_deg=slider_value(self.slope),
            n_steps=int(slider_value(self.n_steps)),
            fixed_step_m=slider_value(self.fixed_m) if self.fixed.value else None,
            weights=self.weights(),
            cost_form=self.cost_form,
        )

    def episode_spec(self) -> EpisodeSpec:
        """The episode the controls describe, for the patient shown, recorded (playback
        shows its motion); ``ValueError`` as ``params``."""
        return episode_spec(self.params(), self._body(), record=True)

    def kt(self) -> tuple[float, float]:
        """[k, t] as the sliders give them (``ValueError`` if typed beyond a slider's end)."""
        return slider_value(self.k), slider_value(self.t)

    @property
    def slope_shown(self) -> float:
        """The slope slider's value as it stands, checked or not: the ground a new body is
        drawn on."""
        return float(self.slope.value)

    # -- put on the controls -----------------------------------------------------------------

    def put(self, profile: Profile) -> Shown:
        """Put a saved profile's gait on the controls, clamped to the sliders' ranges (the
        caller walks it once, after all its values)."""
        gait = profile.gait
        # (versions saved before the per-metre cost were learned on eq. (7), normalised)
        form = gait.get("cost_form", "normalised")
        weights = np.array(profile.weights, dtype=float)
        notes = []
        if weights.max() > 1.0:  # the sliders go to 1; only the weights' ratios matter to PI^2
            weights = weights / weights.max()
            notes.append("weights scaled to the sliders (same ratios)")
        fixed = gait.get("fixed_step_m")
        values: list[tuple[Any, Any]] = [
            (self.k, profile.k),
            (self.t, profile.t),
            (self.slope, profile.slope_deg),
            (self.w1, float(weights[0])),
            (self.w2, float(weights[1])),
            (self.w3, float(weights[2])),
            (self.w4, float(weights[3])),
            (self.cost, COST_LABELS.get(form, COST_LABELS[DEFAULT_COST_FORM])),
            (self.fixed, fixed is not None),
        ]
        if "n_steps" in gait:
            values.append((self.n_steps, int(gait["n_steps"])))
        if fixed is not None:
            values.append((self.fixed_m, float(fixed)))
        self._loading = True
        shown: list[tuple[Any, Any]] = []
        try:
            with self._tab.client.atomic():
                for handle, value in values:
                    clamped = min(max(value, handle.min), handle.max) if ranged(handle) else value
                    if clamped != value:
                        notes.append(f"{handle.label} {value:g} shown as {clamped:g}")
                    handle.value = clamped
                    shown.append((handle, clamped))
        finally:
            self._loading = False
        self._sync_w4()
        return Shown(tuple(shown), tuple(notes))

    def put_kt(self, theta: tuple[float, float]) -> None:
        """Put a learned [k, t] on the sliders (the baseline off: PI^2 learns k and t)."""
        with self._tab.client.atomic():
            self.fixed.value = False
            self.k.value, self.t.value = theta

    # -- the values walked, sent back --------------------------------------------------------

    def show_as_used(self, walked: EpisodeSpec) -> None:
        """Send the browser each episode control's value as walked, if one may have been lost.

        viser's client sends every control's changes through one sender throttled to 50 ms
        that keeps only the newest message: a slider's last change overtaken within 50 ms by
        another control's never arrives, and the slider goes on showing a value the episode,
        and a profile saved from the page, do not use. viser sends a value only when it
        changes on the server, so the message is queued here (viser 1.1's private state).

        Sent only when two or more controls were changed since the browser last agreed (the
        newest change always arrives: one control alone loses nothing), once they have been
        left alone for ``SEND_BACK_QUIET_S``, and while they still describe ``walked`` (after
        a newer change, the episode walked for it decides): a change the browser is still
        sending would otherwise be shown its older value, and the slider would jump back.
        Not the text boxes: a value sent back while one is being typed in would overwrite it.
        What this misses: a control none of whose changes arrived (A, then B, then A again
        within 50 ms: B's one change is lost, and only A is seen), left uncorrected; and a
        change still on its way to the server when the values are sent (made about
        ``SEND_BACK_QUIET_S`` after the last one it received) is shown its older value: that
        slider jumps back, and its next step starts from there.
        """
        controls = self.controls()
        try:
            if self._tab.closed() or self.episode_spec() != walked:
                return
            quiet_s = time.time() - max(c.update_timestamp for c in controls)
            if quiet_s < SEND_BACK_QUIET_S:
                later = threading.Timer(SEND_BACK_QUIET_S - quiet_s, self.show_as_used, (walked,))
                later.daemon = True
                later.start()
                return
            if len(self._tab.touches.take()) < 2:
                return
            for handle in controls:
                impl = handle._impl
                impl.gui_api._websock_interface.queue_message(
                    GuiUpdateMessage(impl.uuid, {"value": impl.value})
                )
        except ValueError:  # the controls describe no episode now (e.g. weights all zero)
            return
        except AttributeError:  # another viser: the episode line still names what was walked
            log.debug("cannot send the controls' values back with this viser", exc_info=True)
