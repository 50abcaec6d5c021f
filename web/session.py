"""One signed-in browser tab of the live view: its controls, its episode, its learning job.

Everything here is per client (viser's ``client.gui`` and ``client.scene``), so two clinicians
in two tabs never disturb each other. The science is the models' (episodes) and the shared job
runner's (learning jobs, cost landscapes); this module only wires controls to them.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
import viser.uplot
from viser._messages import GuiUpdateMessage

from exogait.models.checks import in_range
from exogait.models.cost import CostWeights
from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.gait import DOCUMENTED_GAIT, MAX_SLOPE_DEG
from exogait.models.jitter import (
    DEFAULT_JITTER_M,
    DEFAULT_RUNS,
    JitterCheck,
    JitterOutcome,
    walk_check,
)
from exogait.models.landscape import LandscapeSpec
from exogait.models.learning import LearnSpec
from exogait.models.limits import (
    MAX_EPISODE_STEPS,
    MAX_LAMBDA,
    MAX_SIGMA,
    MAX_UPDATES,
    MAX_VIEWED_STEPS,
    ROLLOUTS_RANGE,
)
from exogait.models.patient import HEIGHT_RANGE_M, MASS_RANGE_KG, Patient
from exogait.models.pi2 import (
    DEFAULT_KT_HIGH,
    DEFAULT_KT_LOW,
    DEFAULT_KT_SIGMA,
    DEFAULT_LAMBDA,
)
from exogait.sessions import Database, SessionsError, exports, signins
from exogait.sessions import jobs as job_store
from exogait.sessions import patients as patient_store
from exogait.sessions import profiles as profile_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.landscape_cache import LandscapeCache
from exogait.sessions.launch import launch, resume
from exogait.sessions.queue import JobQueue, QueueFull, Stopped
from exogait.sessions.stamp import made_by, science_stamp
from exogait.web.background import TabWalk, failure_text
from exogait.web.episodes import EpisodeWorker
from exogait.web.playback import Player, Track
from exogait.web.plots import landscape_image, steps_on_slope
from exogait.web.scene import HehaScene

log = logging.getLogger("exogait.web")

DEMO_PATIENT = "demo patient (75 kg, 1.75 m)"
LANDSCAPE_STILL = (
    "the last patient's landscape is still being walked; Compute comes back when it ends"
)
NO_PROFILE = "none saved yet"
SPEEDS = ("0.25x", "0.5x", "1x", "2x")
CURVES = (
    ("cost", "cost R", (220, 50, 50)),
    ("pitch_variance_deg2", "pitch variance (deg²)", (60, 60, 220)),
    ("m", "stable steps m", (40, 150, 60)),
    ("crutch_load_n", "crutch load (N)", (230, 130, 0)),
)
"""The learning curves of the paper's Fig. 6 a-d, per update."""
NO_CURVE = (np.zeros(1), np.full(1, np.nan))
"""A curve with nothing to draw yet. Not an empty one: uPlot made with no points never sets
its x scale again, and the job's points would never be drawn."""
SEND_BACK_QUIET_S = 0.5
"""How long the episode controls must have been left alone before their values are sent back
to the browser, s: well beyond viser's client throttle (50 ms, later while the page is busy
drawing), so that no change of the browser's is still on its way: the value sent back would
be an older one, and the slider would jump back."""


@dataclass
class LiveContext:
    """What every session shares: the server's database, job runner and landscape cache."""

    db: Database
    jobs: JobQueue
    landscapes: LandscapeCache


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def step_table(result: EpisodeResult) -> str:
    """The per-step table (markdown): stable, crutch load, pitch variance, Z_com, g, h."""
    rows = [
        # Lengths in cm with one decimal (1 mm), so that the panel's narrow columns stay apart.
        "| step | swing | stable | load N | %BW | Vp deg² | Z_com cm | g cm | h cm |",
        "|---:|:---:|:---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in result.steps:
        rows.append(
            f"| {s.index + 1} | {s.swing_side} | {'yes' if s.stable else 'no'} "
            f"| {_fmt(s.crutch_load_n)} | {_fmt(100 * s.crutch_load_bw)} "
            f"| {_fmt(s.pitch_variance_deg2, 2)} | {_fmt(100 * s.z_com_m)} "
            f"| {_fmt(100 * s.g_m)} | {_fmt(100 * s.h_m)} |"
        )
    # A clinician reads "BW" as the patient's own weight: 75 kg where the HEHA's is 98 kg.
    total, own = result.body_mass_kg, result.spec.patient.mass_kg
    rows.append(
        f"\n%BW is of patient and exoskeleton together ({total:.0f} kg, the weight legs and "
        f"crutches carry); of the patient's own {own:g} kg it is {total / own:.2f} times as much."
    )
    return "\n".join(rows)


def episode_summary(result: EpisodeResult) -> str:
    """The episode's cost and outcome, and the settings it walked: should a control's last
    change not have reached the server (viser's client drops some), the page says so."""
    spec = result.spec
    walked = f"**{result.m}/{spec.n_steps}** stable steps"
    fall = f" — stopped: {result.fall}" if result.fall else ""
    gait = (
        f"fixed step {spec.fixed_step_m:.2f} m"
        if spec.fixed_step_m is not None
        else f"k {spec.k:.2f}, t {spec.t:.3f} m"
    )
    w = spec.weights
    load = result.mean_crutch_load_n
    mean = (f"mean crutch load {load:.1f} N over the stable steps" if math.isfinite(load)
            else "no stable step to average the crutch load over")  # fmt: skip
    return (
        f"Cost R = **{result.cost:.4f}** ({spec.cost_form}), {walked}, {mean}{fall}. "
        f"Walked: {gait}, {spec.slope_deg:g} deg, weights {w.w1:.2f} / {w.w2:.2f} / {w.w3:.2f}"
    )


WHOLE = re.compile(r"[+-]?[0-9]+")
DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
DECIMAL_COMMA = re.compile(r"[+-]?[0-9]+,[0-9]+")


def typed_number(
    handle: Any,
    label: str,
    low: float,
    high: float,
    *,
    integer: bool = False,
    low_open: bool = False,
) -> float:
    """The number typed in the text box ``handle``, within [low, high]; ``ValueError`` naming
    the box otherwise. Text boxes, not number inputs: a number input clamps what is typed to
    its range and sends nothing for an empty box or letters, so the page would go on with a
    value other than the one shown, without a word."""
    text = str(handle.value).strip()
    if not text:
        raise ValueError(f"{label}: give a number")
    # A decimal comma ("75,5") as much of Europe writes it; no box here takes thousands.
    number = text.replace(",", ".") if DECIMAL_COMMA.fullmatch(text) else text
    # Plain ASCII decimals only: Python's float() also takes "1_0" and other scripts' digits.
    if not (WHOLE if integer else DECIMAL).fullmatch(number):
        if integer and DECIMAL.fullmatch(number):
            raise ValueError(f"{label} must be a whole number, got {text}")
        raise ValueError(f"{label}: {text!r} is not a number")
    x = int(number) if integer else float(number)
    if low_open and x <= low:
        raise ValueError(f"{label} must be in ({low:g}, {high:g}], got {text}")
    return in_range(label, x, low, high)


def slider_value(handle: Any) -> float:
    """A slider's value, refused (``ValueError`` naming the slider) outside its range: the
    number box beside the slider takes whatever is typed and sends it as typed (the thumb
    stops at the end) until the box loses focus. (viser gives an integer slider, steps N,
    an integer, whatever was typed.)"""
    return in_range(handle.label, handle.value, handle.min, handle.max)


def _ranged(handle: Any) -> bool:
    """Whether a control has a min and a max (a slider), not a checkbox."""
    return getattr(handle, "min", None) is not None and getattr(handle, "max", None) is not None


def _shows(handle: Any, value: Any) -> bool:
    """Whether a control still shows ``value``: a slider within half its step of it (the
    browser may send the value back rounded to the step)."""
    if _ranged(handle):
        return abs(float(handle.value) - float(value)) <= 0.5 * float(handle.step) + 1e-9
    return bool(handle.value == value)


class LiveSession:
    """The controls and state of one browser tab (see the module docstring)."""

    def __init__(
        self, ctx: LiveContext, client: viser.ClientHandle, signed: signins.Signed
    ) -> None:
        self.ctx, self.client, self.user = ctx, client, signed.user
        self.signin_id = signed.signin_id
        self._lock = threading.Lock()
        self._touch_lock = threading.Lock()
        # viser runs callbacks on a pool of threads: two patient changes in quick succession
        # would run at once, and the first, slower to build its patient's 3-D body, would put
        # that body back after the second's, and drop the job the second had just followed.
        # Held too where a job is followed for the patient shown, and where the patient list
        # is re-read (whose setting of the patient re-enters it, through viser's callback).
        self._patient_change = threading.RLock()
        self._touched: set[str] = set()  # controls changed in the browser since it last agreed
        self._closed = False
        self.result: EpisodeResult | None = None
        self.job_id: int | None = None
        self.job_events: list[dict[str, Any]] = []
        self.last_change_at: float | None = None
        self.latencies_s: list[float] = []
        self._landscape: Any = None
        self._patients = patient_store.list_patients(ctx.db, self.user)
        # A tab reopened, or reconnected after a server restart, shows the patient shown last.
        self._shown_patient_id = signins.shown_patient(ctx.db, self.signin_id)
        self.scene = HehaScene(client, self.patient_body(), 12.0)
        self.player = Player(self._show)
        self.player.on_first_frame = self._first_frame
        self.episodes = EpisodeWorker(self._episode_started, self._episode_done, self._failed)
        self._loading_profile = False
        self._job_running = False
        self._starting = False  # a job being launched or resumed by this tab
        self._watch: object | None = None  # the current following of a job (``_follow``)
        self._landscape_for: object | None = None  # the request a landscape shown answers
        self._checked: JitterCheck | None = None  # the jitter check shown or being walked
        self._check_outcome: JitterOutcome | Exception | None = None  # its result, once walked
        self._checked_who = ""  # the patient it was walked for
        self._resumable: Any = None  # an interrupted job of the patient, offered to resume
        self._redrawing = self._redraw_again = False
        self._choosing_version = False
        self._shown_profile: Any = None
        # The shown version's line: the version, what was done, notes, and the controls' values.
        self._profile_shown: tuple[Any, str, list[str], list[tuple[Any, Any]]] | None = None
        self._version_labels: dict[str, int] = {}
        self._build_gui()
        ctx.jobs.add_listener(self._job_queued)
        self._load_profile()
        self._follow_active_job()
        self.rerun()

    # -- the controls ------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.client.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"**exogait live view** — signed in as **{self.user.name}**")
        names = self._patient_names()
        with gui.add_folder("Patient and gait"):
            first = self.patient_row()  # the patient shown last under this sign-in, if any
            self.patient = gui.add_dropdown(
                "Patient",
                tuple(names),
                initial_value=names[0] if first is None else self._patient_label(first),
            )
            self.refresh = gui.add_button("Refresh patient list")
            self.versions = gui.add_dropdown("profile", (NO_PROFILE,), initial_value=NO_PROFILE)
            self.make_active = gui.add_button("Make this version active", disabled=True)
            self.profile_text = gui.add_markdown("")
            k, t = DOCUMENTED_GAIT
            self.k = gui.add_slider("k", DEFAULT_KT_LOW[0], DEFAULT_KT_HIGH[0], 0.01, k)
            self.t = gui.add_slider("t (m)", DEFAULT_KT_LOW[1], DEFAULT_KT_HIGH[1], 0.005, t)
            self.slope = gui.add_slider("slope (deg)", 0.0, MAX_SLOPE_DEG, 0.5, 12.0)
            self.n_steps = gui.add_slider("steps N", 1, MAX_VIEWED_STEPS, 1, 6)
            self.w1 = gui.add_slider("w1 falls", 0.0, 1.0, 0.01, round(1 / 3, 2))
            self.w2 = gui.add_slider("w2 crutch load", 0.0, 1.0, 0.01, round(1 / 3, 2))
            self.w3 = gui.add_slider("w3 pitch variance", 0.0, 1.0, 0.01, round(1 / 3, 2))
            self.fixed = gui.add_checkbox("fixed-step baseline", False)
            self.fixed_m = gui.add_slider("fixed step (m)", 0.05, 0.6, 0.01, 0.15)
            self.save_settings = gui.add_button(
                "Save settings as profile",
                hint="A new active version of the patient's profile: k, t, slope, weights, "
                "steps N and the fixed step, as set here.",
            )
            self.download = gui.add_button(
                "Download gait cycle (CSV)",
                hint="The shown profile version's hip and knee angles over one gait cycle at "
                "100 Hz, for the exoskeleton (walked by physics; the export is logged).",
            )
        with gui.add_folder("New patient", expand_by_default=False):
            self.new_code = gui.add_text("code", "", hint="pseudonymous, e.g. P-017")
            mass_hint = f"{MASS_RANGE_KG[0]:g}-{MASS_RANGE_KG[1]:g} kg"
            self.new_mass = gui.add_text("mass (kg)", "75", hint=mass_hint)
            height_hint = f"{HEIGHT_RANGE_M[0]:g}-{HEIGHT_RANGE_M[1]:g} m"
            self.new_height = gui.add_text("height (m)", "1.75", hint=height_hint)
            self.add_patient = gui.add_button("Add patient")
        with gui.add_folder("Playback"):
            self.status = gui.add_markdown("starting…")
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.paused = gui.add_checkbox("pause", False)
            self.go_step = gui.add_slider("go to step", 1, 6, 1, 1)
            self.detailed = gui.add_checkbox(
                "detailed lighting",
                False,
                hint="Environment map and shadows: needs a GPU. Without one the 3-D view "
                "and this panel's updates lag.",
            )
        with gui.add_folder("Steps"):
            self.table = gui.add_markdown("")
            self.check_button = gui.add_button(
                "Check with crutch jitter",
                hint=f"Walk this gait {DEFAULT_RUNS} more times with the crutches planted "
                f"{1000 * DEFAULT_JITTER_M:g} mm (SD) off, and count the runs that walk all N "
                "steps: a learned gait can sit at the edge of a fall.",
            )
            self.check_text = gui.add_markdown("")
        with gui.add_folder("Learning (PI²)"):
            # The REST API's limits (models/limits.py): a job started here is one it could start.
            k_range = f"{ROLLOUTS_RANGE[0]}-{ROLLOUTS_RANGE[1]}"
            self.n_rollouts = gui.add_text("rollouts K", "5", hint=k_range)
            lam_hint = f"PI²'s temperature, above 0, up to {MAX_LAMBDA:g}"
            self.lam = gui.add_text("lambda", f"{DEFAULT_LAMBDA:g}", hint=lam_hint)
            sigma_hint = f"0-{MAX_SIGMA:g}; not both sigmas 0"
            self.sigma_k = gui.add_text("sigma k", f"{DEFAULT_KT_SIGMA[0]:g}", hint=sigma_hint)
            self.sigma_t = gui.add_text("sigma t (m)", f"{DEFAULT_KT_SIGMA[1]:g}", hint=sigma_hint)
            self.n_updates = gui.add_text("updates", "20", hint=f"1-{MAX_UPDATES}")
            self.start = gui.add_button("Start learning")
            self.cancel = gui.add_button("Cancel", disabled=True)
            self.resume = gui.add_button(
                "Resume job",
                visible=False,
                hint="Continue the interrupted job from its last completed update.",
            )
            self.progress = gui.add_progress_bar(0.0)
            self.job_text = gui.add_markdown("no learning job")
            self.curves = {
                key: gui.add_uplot(
                    NO_CURVE,
                    ({"label": "update"}, {"label": label, "stroke": f"rgb{colour}"}),
                    title=label,
                    scales={"x": {"time": False}},  # x is the update index, not a date
                    aspect=2.5,
                )
                for key, label, colour in CURVES
            }
            self.play_best = gui.add_button("Play best gait so far", disabled=True)
            self.save = gui.add_button("Save as profile", disabled=True)
        with gui.add_folder("Cost landscape", expand_by_default=False):
            self.land_button = gui.add_button("Compute landscape")
            self.land_progress = gui.add_progress_bar(0.0, visible=False)
            self.land_text = gui.add_markdown("")
            self.land_image = gui.add_image(np.full((8, 8, 3), 255, dtype=np.uint8), visible=False)
        closed = self._is_closed
        self.check_walk = TabWalk(self.check_button, "jitter-check", self._show_check, closed)
        self.landscape_walk = TabWalk(
            self.land_button, "landscape", self._landscape_walk_ended, closed
        )
        self.export_walk = TabWalk(self.download, "export", closed=closed)

        act = self._signed_in_to
        for control in self._episode_controls():
            control.on_update(act(self._control_changed))
        self.patient.on_update(act(self._patient_changed))
        self.save_settings.on_click(act(self._save_settings))
        self.versions.on_update(act(self._version_chosen))
        self.make_active.on_click(act(self._make_active))
        self.download.on_click(act(self._download_cycle))
        self.refresh.on_click(act(self._refresh_patients))
        self.add_patient.on_click(act(self._add_patient))
        self.speed.on_update(lambda _e: self.player.set_speed(float(self.speed.value[:-1])))
        self.paused.on_update(lambda _e: self.player.set_paused(self.paused.value))
        self.detailed.on_update(lambda _e: self.scene.set_lighting(self.detailed.value))
        self.go_step.on_update(lambda _e: self._seek_step(int(self.go_step.value) - 1))
        for control in (self.speed, self.paused, self.detailed, self.go_step, self.new_code,
                        self.new_mass, self.new_height, self.n_rollouts, self.lam, self.sigma_k,
                        self.sigma_t, self.n_updates):  # fmt: skip
            control.on_update(self._note_touch)  # these too can overtake an episode control
        self.start.on_click(act(self._start_learning))
        self.cancel.on_click(act(self._cancel_learning))
        self.resume.on_click(act(self._resume_learning))
        self.play_best.on_click(act(self._play_best))
        self.save.on_click(act(self._save_profile))
        self.land_button.on_click(act(self._compute_landscape))
        self.check_button.on_click(act(self._check_jitter))

    def _episode_controls(self) -> tuple[Any, ...]:
        """The controls an episode is walked from: each change walks it again."""
        return (self.k, self.t, self.slope, self.n_steps, self.w1, self.w2, self.w3,
                self.fixed, self.fixed_m)  # fmt: skip

    def _signed_in_to(self, action: Callable[[], None]) -> Callable[[Any], None]:
        """``action`` as a control's callback, run only while the tab's user may still act:
        a sign-in ended since the tab opened (signed out, expired, or its token revoked or
        replaced) stops it at once (the tab's websocket outlives the page request that
        checked the sign-in)."""

        def run(event: Any) -> None:
            self._note_touch(event)
            try:
                if self.ctx.jobs.stopping:  # stopping, or another server has the database
                    self._refused(Stopped())
                    return
                if not self._still_signed_in():
                    self.notify("Signed out", "this sign-in has ended (signed out, expired, or "
                                "your API token was revoked or replaced): reload the page and "
                                "sign in again", error=True)  # fmt: skip
                    return
                action()
            except DATABASE_UNAVAILABLE:  # the check, or the action's own reads and writes
                self.notify("Database unreachable", "nothing was changed; try again in a "
                            "moment", error=True)  # fmt: skip

        return run

    def _note_touch(self, event: Any) -> None:
        """Remember a control the browser changed (not one this session set)."""
        if event.client_id is not None:
            with self._touch_lock:
                self._touched.add(event.target.label)

    def _still_signed_in(self) -> bool:
        """Whether the tab's sign-in still holds (``sessions.signins``)."""
        return signins.still_valid(self.ctx.db, self.signin_id)

    @staticmethod
    def _patient_label(p: Any) -> str:
        return f"{p.code} (#{p.id}, {p.mass_kg:g} kg, {p.height_m:g} m)"

    def _patient_names(self) -> list[str]:
        """The dropdown's entries: the clinician's patients, or the demo body if none."""
        return [self._patient_label(p) for p in self._patients] or [DEMO_PATIENT]

    def patient_row(self) -> Any | None:
        """The patient the dropdown shows (before it exists: the one it will first show)."""
        names = [self._patient_label(p) for p in self._patients]
        value = self.patient.value if hasattr(self, "patient") else None
        if value in names:
            return self._patients[names.index(value)]
        shown = [p for p in self._patients if p.id == self._shown_patient_id]
        return (shown or self._patients or [None])[0]

    def patient_body(self) -> Patient:
        row = self.patient_row()
        return row.body() if row is not None else Patient()

    def weights(self) -> CostWeights:
        return CostWeights(*(slider_value(w) for w in (self.w1, self.w2, self.w3)))

    def episode_spec(self) -> EpisodeSpec:
        """The episode the controls describe (``ValueError`` if a slider is out of range)."""
        return EpisodeSpec(
            k=slider_value(self.k),
            t=slider_value(self.t),
            slope_deg=slider_value(self.slope),
            n_steps=int(slider_value(self.n_steps)),
            fixed_step_m=slider_value(self.fixed_m) if self.fixed.value else None,
            patient=self.patient_body(),
            weights=self.weights(),
        )

    def notify(self, title: str, body: str, error: bool = False) -> None:
        self.client.add_notification(
            title, body, auto_close_seconds=6.0, color="red" if error else "blue"
        )

    # -- episodes ----------------------------------------------------------------------------

    def rerun(self) -> None:
        """Walk the episode of the current controls now (abandoning one in progress)."""
        self._show_check()  # says so if the check shown is of other settings now
        self._show_profile_line()  # and the profile's line, if they moved from it
        try:
            spec = self.episode_spec()
        except ValueError as exc:  # e.g. all three weights at zero
            self.status.content = f"**Cannot walk:** {exc}"
            self.table.content = ""
            self.episodes.abandon()  # the last episode is not these controls' any more
            self.player.clear()
            return
        self.last_change_at = time.perf_counter()
        self.status.content = "simulating…"
        self.episodes.request(spec)

    def _refresh_patients(self, select_id: int | None = None) -> None:
        """Re-read the clinician's patients (added or renamed since the tab opened); keep the
        one shown, or show ``select_id``."""
        with self._patient_change:
            current = self.patient_row()
            wanted = select_id if select_id is not None else (current.id if current else None)
            self._patients = patient_store.list_patients(self.ctx.db, self.user)
            names = self._patient_names()
            keep = [self._patient_label(p) for p in self._patients if p.id == wanted]
            self.patient.options = tuple(names)
            self.patient.value = keep[0] if keep else names[0]

    def _add_patient(self) -> None:
        """A new patient of this clinician, from the form; shown at once."""
        numbers, errors = [], []
        boxes = ((self.new_mass, "mass (kg)", MASS_RANGE_KG),
                 (self.new_height, "height (m)", HEIGHT_RANGE_M))  # fmt: skip
        for box, label, (low, high) in boxes:
            try:
                numbers.append(typed_number(box, label, low, high))
            except ValueError as exc:
                errors.append(str(exc))
        if errors:  # both boxes' errors at once, not one after the other
            self.notify("Patient not added", "; ".join(errors), error=True)
            return
        mass, height = numbers
        try:
            p = patient_store.create_patient(
                self.ctx.db, self.user, code=self.new_code.value.strip(), mass_kg=mass,
                height_m=height,
            )  # fmt: skip
        except (ValueError, SessionsError) as exc:  # a box empty or out of range, a taken code
            self.notify("Patient not added", str(exc), error=True)
            return
        self.new_code.value = ""
        self.notify("Patient added", f"{p.code}: {p.mass_kg:g} kg, {p.height_m:g} m")
        self._refresh_patients(select_id=p.id)

    def _patient_changed(self) -> None:
        with self._patient_change:  # one at a time, each for the patient chosen by then
            self._show_patient()

    def _show_patient(self) -> None:
        row = self.patient_row()
        signins.show_patient(self.ctx.db, self.signin_id, None if row is None else row.id)
        body = self.patient_body()
        if body != self.scene.patient:
            self.scene = HehaScene(self.client, body, float(self.slope.value), self.detailed.value)
        # The learning panel and the landscape were the other patient's: what they hold
        # (Save as profile, Play best, Cancel) must not act on this one.
        self._unfollow()
        with self._lock:
            self._landscape = None
            self._landscape_for = None  # one still being walked is the other patient's
        self.land_image.visible = False
        self.land_progress.visible = False
        # One still walking keeps its button disabled until it ends (``TabWalk``), whose
        # end clears this line: written so that the walk cannot end in between.
        self.landscape_walk.when_idle_or_walking(
            lambda walking: setattr(self.land_text, "content", LANDSCAPE_STILL if walking else "")
        )
        with self._lock:
            self._checked = self._check_outcome = None  # one being walked is the other's
        self._show_check()
        self._load_profile()
        self._follow_active_job()
        self.rerun()

    def _control_changed(self) -> None:
        if not self._loading_profile:  # a loaded profile walks once, after all its values
            self.rerun()
            self._redraw_landscape_soon()  # its marker of the current gait

    # -- profiles ----------------------------------------------------------------------------

    def _load_profile(self, version: int | None = None, what: str = "loaded") -> None:
        """Put a version of the patient's profile on the controls, the active one unless
        ``version``: the gait a clinician saved is the one they find when they come back.
        Without one the controls stay as they are."""
        row = self.patient_row()
        try:
            versions = profile_store.list_versions(self.ctx.db, self.user, row.id) if row else []
        except SessionsError as exc:  # e.g. the patient was deleted since the list was read
            versions, error = [], f"**No profile:** {exc}"
        else:
            error = "no saved profile" if row else ""
        wanted = [p for p in versions if (p.version == version if version else p.is_active)]
        profile = self._shown_profile = wanted[0] if wanted else None
        self._version_labels = {self._version_label(p): p.version for p in reversed(versions)}
        self._choosing_version = True
        try:
            self.versions.options = tuple(self._version_labels) or (NO_PROFILE,)
            self.versions.value = self._version_label(profile) if profile else NO_PROFILE
        finally:
            self._choosing_version = False
        self.make_active.disabled = profile is None or profile.is_active
        if profile is None:
            self._profile_shown = None
            self.profile_text.content = error
            return
        gait = profile.gait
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
            (self.fixed, fixed is not None),
        ]
        if "n_steps" in gait:
            values.append((self.n_steps, int(gait["n_steps"])))
        if fixed is not None:
            values.append((self.fixed_m, float(fixed)))
        self._loading_profile = True
        shown: list[tuple[Any, Any]] = []
        try:
            with self.client.atomic():
                for handle, value in values:
                    clamped = min(max(value, handle.min), handle.max) if _ranged(handle) else value
                    if clamped != value:
                        notes.append(f"{handle.label} {value:g} shown as {clamped:g}")
                    handle.value = clamped
                    shown.append((handle, clamped))
        finally:
            self._loading_profile = False
        self._profile_shown = (profile, what, notes, shown)
        self._show_profile_line()

    def _show_profile_line(self) -> None:
        """The shown version's line, saying so once the controls have moved from it: the
        download exports the version, not the controls."""
        if self._profile_shown is None:
            return
        profile, what, notes, shown = self._profile_shown
        line = self._profile_line(profile, what, notes)
        if not all(_shows(handle, value) for handle, value in shown):
            line += (
                ". **The controls have moved from it**: Download exports this version; "
                "Save settings saves the controls"
            )
        self.profile_text.content = line

    @staticmethod
    def _version_label(profile: Any) -> str:
        active = ", active" if profile.is_active else ""
        return (
            f"v{profile.version}{active}: k {profile.k:.2f}, t {profile.t:.3f} m, "
            f"{profile.slope_deg:g} deg ({profile.created_at:%Y-%m-%d})"
        )

    def _version_chosen(self) -> None:
        if self._choosing_version or self.versions.value not in self._version_labels:
            return
        self._load_profile(self._version_labels[self.versions.value])
        self.rerun()
        self._redraw_landscape_soon()  # the version's settings may not be the landscape's

    def _make_active(self) -> None:
        row, shown = self.patient_row(), self._shown_profile
        if row is None or shown is None:
            return
        try:
            p = profile_store.activate(self.ctx.db, self.user, row.id, shown.version)
        except SessionsError as exc:
            self.notify("Not activated", str(exc), error=True)
            return
        self.notify("Profile activated", f"version {p.version} of {row.code}'s profile")
        self._load_profile(p.version, "made active")

    @staticmethod
    def _profile_line(profile: Any, what: str, notes: list[str]) -> str:
        state = "active" if profile.is_active else "not the active one"
        line = (
            f"profile version {profile.version} ({state}, "
            f"{profile.created_at:%Y-%m-%d %H:%M} UTC): {what}"
        )
        if profile.stamp != science_stamp():
            line += (
                f". **Saved under another version of the science** ({made_by(profile.stamp)}): "
                "check that its gait still walks as it did"
            )
        return line + "".join(f"; {note}" for note in notes)

    def _download_cycle(self) -> None:
        """The shown profile version's gait cycle as CSV, walked on the job runner (as the
        REST API walks it)."""
        row, profile = self.patient_row(), self._shown_profile
        if row is None or profile is None:
            why = "save one first" if row else "the demo patient has none: add a patient first"
            self.notify("Not exported", f"only a saved profile is exported: {why}", True)
            return

        def work() -> None:
            try:
                body = row.body()
                spec = exports.profile_cycle_spec(profile, body)
                cycle = exports.exportable_cycle(self.ctx.jobs.walk([spec])[0], profile)
                profile_store.record_export(
                    self.ctx.db, self.user, profile.id, "csv", exports.walked_for(body)
                )
                name = f"{row.code}_profile_v{profile.version}_gait_cycle.csv"
                self.client.send_file_download(
                    name, exports.cycle_csv(cycle).encode(), save_immediately=True
                )
            except exports.UnstableCycle as exc:
                self.notify("Not exported", str(exc), error=True)
            except Exception as exc:
                log.exception("gait cycle export failed")
                self.notify("Not exported", failure_text(exc), error=True)

        self.export_walk.start(lambda: None, work)  # one at a time: each export is logged

    def _save_settings(self) -> None:
        row = self.patient_row()
        if row is None:
            self.notify("Not saved", "the demo patient has no profile: add a patient first", True)
            return
        try:
            spec = self.episode_spec()
            p = profile_store.create_version(
                self.ctx.db,
                self.user,
                row.id,
                k=spec.k,
                t=spec.t,
                slope_deg=spec.slope_deg,
                weights=spec.weights,
                gait={"n_steps": spec.n_steps, "fixed_step_m": spec.fixed_step_m},
            )
        except (SessionsError, ValueError) as exc:
            self.notify("Not saved", str(exc), error=True)
            return
        self.notify("Profile saved", f"version {p.version} of {row.code}'s profile, active")
        self._load_profile(p.version, "saved from these settings")

    def _episode_started(self, spec: EpisodeSpec, track: Track) -> None:
        if abs(spec.slope_deg - self.scene.slope_deg) > 1e-9:
            self.scene.set_slope(spec.slope_deg)
        self.player.play(track)

    def _first_frame(self, _track: Track) -> None:
        if self.last_change_at is not None:
            self.latencies_s.append(time.perf_counter() - self.last_change_at)
            self.last_change_at = None

    def _episode_done(self, spec: EpisodeSpec, result: EpisodeResult) -> None:
        self.result = result
        self.player.play(Track.of(result), at_s=self.player.now_s())
        self.status.content = episode_summary(result)
        self.table.content = step_table(result)
        self.go_step.max = max(len(result.steps), 1)
        self._show_controls_as_used(spec)

    def _show_controls_as_used(self, walked: EpisodeSpec) -> None:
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
        controls = self._episode_controls()
        try:
            if self._closed or self.episode_spec() != walked:
                return
            quiet_s = time.time() - max(c.update_timestamp for c in controls)
            if quiet_s < SEND_BACK_QUIET_S:
                later = threading.Timer(
                    SEND_BACK_QUIET_S - quiet_s, self._show_controls_as_used, (walked,)
                )
                later.daemon = True
                later.start()
                return
            with self._touch_lock:
                touched, self._touched = self._touched, set()
            if len(touched) < 2:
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

    def _failed(self, _spec: EpisodeSpec, message: str) -> None:
        self.status.content = f"**The episode failed:** {message}"

    def _seek_step(self, step: int) -> None:
        track = self.player.track
        if track is None or not track.complete:
            return
        t = track.step_start(step)
        if t is not None:
            self.player.seek(t)

    def _show(self, track: Track, frame: int) -> None:
        pose = track.poses[frame]
        path, side, text = None, None, ""
        result = track.result
        if result is not None and pose.step is not None and pose.step < len(result.swing_paths):
            step = result.steps[pose.step]
            path, side = result.swing_paths[pose.step], step.swing_side
            text = f"goal g = {100 * step.g_m:.1f} cm, h = {100 * step.h_m:.1f} cm"
        self.scene.show(pose, path, side, text)

    # -- learning ----------------------------------------------------------------------------

    def learn_spec(self) -> LearnSpec:
        spec = self.episode_spec()
        if spec.n_steps > MAX_EPISODE_STEPS:  # the page plays longer episodes than a job walks
            raise ValueError(
                f"a learning job walks at most {MAX_EPISODE_STEPS} steps per episode; "
                f"set steps N to {MAX_EPISODE_STEPS} or fewer"
            )
        lam = typed_number(self.lam, "lambda", 0.0, MAX_LAMBDA, low_open=True)
        return LearnSpec(
            k0=spec.k,
            t0=spec.t,
            slope_deg=spec.slope_deg,
            n_steps=spec.n_steps,
            n_rollouts=int(
                typed_number(self.n_rollouts, "rollouts K", *ROLLOUTS_RANGE, integer=True)
            ),
            n_updates=int(typed_number(self.n_updates, "updates", 1, MAX_UPDATES, integer=True)),
            sigma=(
                typed_number(self.sigma_k, "sigma k", 0.0, MAX_SIGMA),
                typed_number(self.sigma_t, "sigma t (m)", 0.0, MAX_SIGMA),
            ),
            lam=lam,
            weights=spec.weights,
            patient=spec.patient,
        )

    def _start_learning(self) -> None:
        row = self.patient_row()
        if row is None:
            self.notify("No patient", "Learning needs a patient of yours in the database: "
                        "add one under New patient first.", error=True)  # fmt: skip
            return
        try:
            spec = self.learn_spec()
        except ValueError as exc:
            self.notify("Cannot start learning", str(exc), error=True)
            return
        if self.fixed.value:
            # The baseline has no parameter to learn: say so rather than learn silently
            # something other than what the page shows.
            self.notify(
                "Learning k and t",
                "PI² learns the CoM-following goal's k and t from the sliders' values; the "
                "fixed-step baseline takes no part in learning.",
            )
        with self._lock:  # a second click before Start is disabled in the browser
            if self._job_running or self._starting:
                return
            self._starting = True
        try:
            job = launch(self.ctx.db, self.ctx.jobs, self.user, spec, row.id)
            self._follow(job.id)
        except (QueueFull, Stopped) as exc:
            self._refused(exc)
        except SessionsError as exc:
            self.notify("Cannot start learning", str(exc), error=True)
        finally:
            with self._lock:
                self._starting = False

    def _refused(self, exc: QueueFull | Stopped) -> None:
        """The runner took no job: say why (a full queue clears; a stopped runner does not)."""
        if isinstance(exc, QueueFull):
            self.notify("Queue full", "The job queue is full; try again later.", error=True)
        else:
            self.notify("This server has stopped serving", "it is stopping, or another "
                        "server now serves its database: nothing more is done or saved here; "
                        "reload the page once it is back (an administrator restarts it)",
                        error=True)  # fmt: skip

    def _cancel_learning(self) -> None:
        # A waiting job is cancelled at once, and its end event says so.
        if self.job_id is None:
            return
        try:
            outcome = self.ctx.jobs.cancel(self.job_id)
        except DATABASE_UNAVAILABLE:  # a repeated cancel of a job ended during an outage
            self.notify("Cancel not recorded yet", "the database is unreachable; it is "
                        "recorded when the database is back", error=True)  # fmt: skip
            return
        if outcome == "requested":
            self.job_text.content = f"job {self.job_id}: cancelling after this update…"

    def _job_queued(self, job_id: int) -> None:
        """A job was queued anywhere (this page, another tab, the REST API): follow it if it
        is for the patient shown here and this user may see it."""
        if self._closed or job_id == self.job_id:
            return
        threading.Thread(target=self._maybe_follow, args=(job_id,), daemon=True).start()

    def _maybe_follow(self, job_id: int) -> None:
        try:
            if not self._still_signed_in():  # a revoked tab is shown nothing new
                return
            job = job_store.get_job(self.ctx.db, self.user, job_id)
        except DATABASE_UNAVAILABLE:  # the job is followed on the next page open
            return
        with self._patient_change:  # the patient checked is the one still shown
            row = self.patient_row()
            if job is None or row is None or job.patient_id != row.id:
                return
            with self._lock:  # this tab's own job (being started or resumed here) is followed
                own = job_id == self.job_id or self._starting
                running = self._job_running
            if own:
                return
            if running:  # the job shown goes on being shown (and cancellable) here
                self.notify(
                    "Another learning job",
                    f"job {job_id} was queued for {row.code} too (another tab or a script); "
                    f"job {self.job_id} stays shown here",
                )
                return
            self._follow(job_id)

    def _follow_active_job(self) -> None:
        """On opening (or switching patient), pick up a job already running for the patient."""
        row = self.patient_row()
        if row is None:
            return
        # Not the patient's finished jobs, however many. Queued ones are read first: a job
        # that starts between the two reads is then in one of them.
        found = {
            status: job_store.list_jobs(
                self.ctx.db, self.user, status=status, patient_id=row.id, history=False
            )
            for status in ("queued", "running")
        }
        for job in found["running"] + found["queued"]:
            if self.ctx.jobs.active(job.id):
                self._follow(job.id)
                return
        # None runs: the patient's newest job, if a server stop interrupted it, can go on
        # from here (not an older one: the clinician has moved on since).
        stopped = job_store.list_jobs(
            self.ctx.db, self.user, status="interrupted", patient_id=row.id, history=False
        )
        if stopped and not job_store.list_jobs(
            self.ctx.db, self.user, patient_id=row.id, after_id=stopped[-1].id, limit=1,
            history=False,
        ):  # fmt: skip
            self._offer_resume(stopped[-1])

    def _offer_resume(self, job: Any) -> None:
        with self._lock:
            self._resumable = job
        self.job_text.content = (
            f"job {job.id}: interrupted ({job.error or 'the server stopped'}); "
            "Resume job continues it from its last completed update"
        )
        self.resume.visible = True

    def _resume_learning(self) -> None:
        with self._lock:
            job, self._resumable = self._resumable, None
        if job is None:
            return
        self.resume.visible = False
        with self._lock:
            self._starting = True
        try:
            self._follow(resume(self.ctx.db, self.ctx.jobs, job).id)
        except (QueueFull, Stopped) as exc:
            self._refused(exc)
            self._offer_resume(job)
        except SessionsError as exc:  # resumed elsewhere meanwhile, another science version
            self.notify("Not resumed", str(exc), error=True)
        except BaseException:
            self._offer_resume(job)  # e.g. the database went away: it can be tried again
            raise
        finally:
            with self._lock:
                self._starting = False

    def _follow(self, job_id: int) -> None:
        with self._lock:
            if job_id == self.job_id:
                return
            self.job_id = job_id
            self.job_events = []
            self._job_running = True
            self._resumable = None
            # This following's own: a relay of an earlier following of the same job (the
            # patient chosen away and back) replays every event, and must show none.
            watch = self._watch = object()
        self.resume.visible = False
        self.job_text.content = f"job {job_id}: queued"
        self._reset_job_panel(running=True)
        if not self.ctx.jobs.watch(job_id, lambda e: self._job_event(watch, job_id, e)):
            self.job_text.content = f"job {job_id}: already finished"
            self._job_ended()

    def _unfollow(self) -> None:
        """Show no job (the patient changed): the job itself runs on."""
        with self._lock:
            self.job_id = None
            self.job_events = []
            self._job_running = False
            self._resumable = None
            self._watch = None
        self.resume.visible = False
        self.job_text.content = "no learning job"
        self._reset_job_panel(running=False)

    def _reset_job_panel(self, running: bool) -> None:
        self.progress.value = 0.0
        self.cancel.disabled = not running
        self.start.disabled = running  # one job per tab at a time: a second would orphan it
        self.save.disabled = True
        self.play_best.disabled = True
        for plot in self.curves.values():
            plot.data = NO_CURVE

    def _job_ended(self, job_id: int | None = None) -> bool:
        """The followed job (``job_id``, if given) has ended; False if another is followed
        by now (its panel is left alone)."""
        with self._lock:
            if job_id is not None and job_id != self.job_id:
                return False
            self._job_running = False
        self.cancel.disabled = True
        self.start.disabled = False
        return True

    def _job_event(self, watch: object, job_id: int, event: dict[str, Any]) -> None:
        with self._lock:
            current = watch is self._watch
        if not current or self._closed:
            return
        try:
            self._show_job_event(job_id, event)
        except Exception:  # the relay thread must live on to deliver the end
            log.exception("showing an event of job %s failed", job_id)

    def _show_job_event(self, job_id: int, event: dict[str, Any]) -> None:
        if job_id != self.job_id:
            return
        if event["type"] == "update":
            with self._lock:
                self.job_events.append(event)
                updates = [e for e in self.job_events if e["type"] == "update"]
            x = np.array([e["index"] for e in updates], dtype=float)
            for key, plot in self.curves.items():
                y = np.array([np.nan if e[key] is None else e[key] for e in updates], float)
                plot.data = (x, y)
            self.progress.value = 100.0 * min(1.0, (event["index"] + 1) / (event["n_updates"] + 1))
            eta = event.get("eta_s")
            k, t = event["theta"]
            self.job_text.content = (
                f"job {job_id}: update {event['index']}/{event['n_updates']}, "
                f"[k, t] = [{k:.3f}, {t:.3f}], cost {event['cost']:.4f}, "
                f"m = {event['m']}/{event['n_steps']}"
                + (f", about {eta:.0f} s left" if eta is not None else "")
            )
            self.play_best.disabled = False
            self._redraw_landscape()
        elif event["type"] == "started":
            with self._lock:
                done = sum(e["type"] == "update" for e in self.job_events)
            self.job_text.content = (
                f"job {job_id}: running again after its {done} earlier updates"
                if done  # a resumed job: its earlier updates came first
                else f"job {job_id}: running, waiting for its first update"
            )
        elif event["type"] == "end":
            status = event["status"]
            if not self._job_ended(job_id):
                return
            # The best evaluated gait is what saves (a stopped job's best so far), unless
            # it fell (``save_job`` refuses it).
            best = self._best_update()
            walked = best is not None and best["m"] >= best["n_steps"]
            ended = status in ("succeeded", "cancelled", "interrupted")
            self.save.disabled = not (ended and walked)
            if status == "succeeded":
                self.progress.value = 100.0
            detail = f" ({event['error']})" if event.get("error") else ""
            result = event.get("result")
            if result:  # the job's best evaluated gait, what "Save as profile" stores
                k, t = result["theta"]
                detail = (
                    f", learned [k, t] = [{k:.3f}, {t:.3f}] (update {result['update']}, "
                    f"cost {result['evaluation']['cost']:.4f})"
                )
            elif ended and best is not None and walked:  # stopped before its result
                k, t = best["theta"]
                detail += (
                    f", best so far [k, t] = [{k:.3f}, {t:.3f}] (update {best['index']}, "
                    f"cost {best['cost']:.4f}): Save as profile stores it"
                )
            if ended and best is not None and not walked:
                detail += "; its best gait fell: nothing to save"
            self.job_text.content = f"job {job_id}: {status}{detail}"

    def _best_update(self) -> dict[str, Any] | None:
        """The followed job's update event whose evaluation cost least so far."""
        with self._lock:
            updates = [e for e in self.job_events if e["type"] == "update"]
        return job_store.best_update(updates, cost=lambda e: e["cost"])

    def best_theta(self) -> tuple[float, float] | None:
        """The evaluated [k, t] with the lowest cost so far in the followed job."""
        best = self._best_update()
        if best is None:
            return None
        return float(best["theta"][0]), float(best["theta"][1])

    def _play_best(self) -> None:
        theta = self.best_theta()
        if theta is None:
            return
        with self.client.atomic():
            self.fixed.value = False
            self.k.value, self.t.value = theta
        self.rerun()

    def _save_profile(self) -> None:
        row, job_id = self.patient_row(), self.job_id
        if job_id is None or row is None:
            return
        try:
            job = job_store.get_job(self.ctx.db, self.user, job_id)
            if job is None or job.patient_id != row.id:  # never another patient's gait
                self.notify("Not saved", f"job {job_id} is not {row.code}'s", error=True)
                return
            p = profile_store.save_job(self.ctx.db, self.user, job_id)
        except SessionsError as exc:
            self.notify("Not saved", str(exc), error=True)
            return
        self.save.disabled = True  # once: a second click would store the same gait again
        self.notify("Profile saved", f"version {p.version} of {row.code}'s profile, active")
        self.job_text.content += f" — saved as profile version {p.version}"
        self._load_profile(p.version, "saved from the learned gait")
        self.rerun()  # the learned [k, t] is on the controls now

    # -- the gait's margin -------------------------------------------------------------------

    def _check_of_controls(self) -> JitterCheck:
        """The jitter check of the controls' gait. The weights are left out: they change the
        cost, not whether a run walks all N steps."""
        return JitterCheck(dataclasses.replace(self.episode_spec(), weights=CostWeights()))

    def _check_jitter(self) -> None:
        """Walk the controls' gait ``DEFAULT_RUNS`` times with jittered crutch placements on
        the job runner (``server.jitter``); say in how many runs it walked all N steps."""
        try:
            check = self._check_of_controls()
        except ValueError as exc:
            self.notify("Cannot check", str(exc), error=True)
            return
        row = self.patient_row()

        def prepare() -> None:
            with self._lock:
                self._checked, self._check_outcome = check, None
                self._checked_who = row.code if row is not None else "demo patient"
            self._show_check()

        def work() -> None:
            try:
                outcome: JitterOutcome | Exception = walk_check(check, self.ctx.jobs.walk)
            except Exception as exc:
                log.exception("jitter check failed")
                outcome = exc
            with self._lock:
                if self._checked is check:  # not another patient's since
                    self._check_outcome = outcome
            self._show_check()

        self.check_walk.start(prepare, work)

    def _show_check(self) -> None:
        """The check's line, from its state (written under the lock, so that a control
        change and a finishing check cannot write their lines in the wrong order)."""
        with self._lock:
            check, outcome, who = self._checked, self._check_outcome, self._checked_who
            if check is None:
                text = (
                    "the last patient's check is still walking; Check comes back when it ends"
                    if self.check_walk.walking
                    else ""
                )
            elif outcome is None:
                text = f"walking {check.runs} runs on the job runner…"
            elif isinstance(outcome, Exception):
                text = f"**The check failed:** {failure_text(outcome)}"
            else:
                text = f"{who}: {self._check_caption(outcome)}"
                try:
                    current = self._check_of_controls() == check
                except ValueError:  # the controls describe no episode (all weights zero)
                    current = False
                if not current:
                    text += ". **Checked for other settings**: check again"
            self.check_text.content = text

    @staticmethod
    def _check_caption(outcome: JitterOutcome) -> str:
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

    # -- the cost landscape ------------------------------------------------------------------

    def landscape_spec(self) -> LandscapeSpec:
        return LandscapeSpec(self.episode_spec())  # it drops the fixed step and recording

    def _compute_landscape(self) -> None:
        try:
            spec = self.landscape_spec()
        except ValueError as exc:
            self.notify("Cannot compute", str(exc), error=True)
            return
        asked = object()  # another patient chosen meanwhile: this one is no longer shown
        n = len(spec.ks) * len(spec.ts)

        def prepare() -> None:
            with self._lock:
                self._landscape_for = asked
            self.land_progress.visible = True
            self.land_progress.value = 0.0
            self.land_text.content = f"walking {n} episodes on the job runner…"

        def current() -> bool:
            with self._lock:
                return self._landscape_for is asked

        def progress(done: int, total: int) -> None:
            if current():
                self.land_progress.value = 100.0 * done / total
                self.land_text.content = f"walked {done}/{total} episodes…"

        def work() -> None:
            try:
                landscape = self.ctx.landscapes.get(spec, progress)
                with self._lock:
                    if self._landscape_for is not asked:
                        return
                    self._landscape = landscape
                self._redraw_landscape()
            except Exception as exc:
                log.exception("landscape failed")
                if current():
                    self.land_text.content = f"**The landscape failed:** {failure_text(exc)}"

        self.landscape_walk.start(prepare, work)

    def _landscape_walk_ended(self) -> None:
        self.land_progress.visible = False
        with self._lock:
            for_another = self._landscape_for is None  # the patient changed while it walked
        if for_another:
            self.land_text.content = ""  # (it said the last patient's was still walking)

    def _redraw_landscape(self) -> None:
        landscape = self._landscape
        if landscape is None:
            return
        with self._lock:
            path = [tuple(e["theta"]) for e in self.job_events if e["type"] == "update"]
        try:
            current: tuple[float, float] | None = (slider_value(self.k), slider_value(self.t))
        except ValueError:  # a number typed beyond a slider's end: no gait, no marker
            current = None
        self.land_image.image = landscape_image(landscape, path, current, self.best_theta())
        self.land_image.visible = True
        self.land_text.content = self._landscape_caption(landscape.spec)

    def _landscape_caption(self, spec: LandscapeSpec) -> str:
        row = self.patient_row()
        who = row.code if row is not None else "demo patient"
        line = (
            f"{who}: {len(spec.ks)} x {len(spec.ts)} grid, {steps_on_slope(spec)} (grey cells fell)"
        )
        try:
            same = self.landscape_spec() == spec
        except ValueError:  # the controls describe no episode (all weights zero)
            same = False
        return line if same else line + ". **Computed for other settings**: compute it again"

    def _redraw_landscape_soon(self) -> None:
        """Redraw the landscape off the callback thread, once more if asked meanwhile (a
        slider drag asks many times; drawing takes tens of milliseconds)."""
        if self._landscape is None:
            return
        with self._lock:
            if self._redrawing:
                self._redraw_again = True
                return
            self._redrawing = True

        def work() -> None:
            while True:
                try:
                    self._redraw_landscape()
                except Exception:
                    log.exception("landscape redraw failed")
                with self._lock:
                    if not self._redraw_again:
                        self._redrawing = False
                        return
                    self._redraw_again = False

        threading.Thread(target=work, name="exogait-landscape-redraw", daemon=True).start()

    # -- lifetime ----------------------------------------------------------------------------

    def signed_out(self) -> None:
        """The tab's sign-in ended: stop, and show nothing of any patient any more."""
        self.close()
        self.client.scene.reset()
        self.client.gui.reset()
        self.client.gui.add_markdown(
            "**Signed out.** This sign-in has ended (signed out, expired, or the API token was "
            "revoked or replaced). Reload the page to sign in again."
        )

    def _is_closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        self._closed = True
        self.ctx.jobs.remove_listener(self._job_queued)
        self.episodes.close()
        self.player.close()
