"""The PI^2 learning job of the patient shown: its settings, Start, Cancel and Resume, and the
job followed (this tab's, or one queued for the patient anywhere: another tab, the REST API)
with its progress, learning curves, best gait so far and Save as profile.

A job is made as the REST API makes one: a ``LearnParams`` request turned into a spec by
``sessions.requests``, after the page's own checks of the typed settings.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

from exogait.models.certification import MAX_RUNS
from exogait.models.learning import LearnSpec
from exogait.models.limits import (
    CERTIFY_RUNS,
    MAX_EPISODE_STEPS,
    MAX_LAMBDA,
    MAX_ROBUST_RUNS,
    MAX_SIGMA,
    MAX_UPDATES,
    ROBUST_RUNS,
    ROLLOUTS_RANGE,
)
from exogait.models.pi2 import DEFAULT_KT_SIGMA, DEFAULT_LAMBDA
from exogait.sessions import SessionsError
from exogait.sessions import jobs as job_store
from exogait.sessions import profiles as profile_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.launch import launch, resume
from exogait.sessions.queue import QueueFull, Stopped
from exogait.sessions.requests import EpisodeParams, LearnParams, learn_spec
from exogait.sessions.tables import Job
from exogait.sessions.tables import Patient as PatientRow
from exogait.web.panels import job_view
from exogait.web.panels.controls import requested, typed_number
from exogait.web.panels.tab import Tab

log = logging.getLogger("exogait.web")

KT = tuple[float, float]


class LearningPanel:
    """The Learning (PI²) folder. ``patient()`` is the patient shown (None: the demo body,
    which cannot learn); ``gait()`` the gait controls' request, the job's start and episode;
    ``play(theta)`` puts a [k, t] on the controls and walks it; ``saved(version)`` runs
    after a job's gait was saved as that profile version; ``updated()`` after each update
    shown (the landscape draws the path)."""

    def __init__(
        self,
        tab: Tab,
        patient: Callable[[], PatientRow | None],
        gait: Callable[[], EpisodeParams],
        play: Callable[[KT], None],
        saved: Callable[[int], None],
        updated: Callable[[], None],
    ) -> None:
        self._tab, self._patient, self._gait = tab, patient, gait
        self._play, self._saved, self._updated = play, saved, updated
        gui = tab.client.gui
        # The REST API's limits (models/limits.py): a job started here is one it could start.
        k_range = f"{ROLLOUTS_RANGE[0]}-{ROLLOUTS_RANGE[1]}"
        self.n_rollouts = gui.add_text("rollouts K", "5", hint=k_range)
        lam_hint = f"PI²'s temperature, above 0, up to {MAX_LAMBDA:g}"
        self.lam = gui.add_text("lambda", f"{DEFAULT_LAMBDA:g}", hint=lam_hint)
        sigma_hint = f"0-{MAX_SIGMA:g}; not both sigmas 0"
        self.sigma_k = gui.add_text("sigma k", f"{DEFAULT_KT_SIGMA[0]:g}", hint=sigma_hint)
        self.sigma_t = gui.add_text("sigma t (m)", f"{DEFAULT_KT_SIGMA[1]:g}", hint=sigma_hint)
        self.n_updates = gui.add_text("updates", "20", hint=f"1-{MAX_UPDATES}")
        self.robust_runs = gui.add_text(
            "robust runs M", f"{ROBUST_RUNS}",
            hint=f"1-{MAX_ROBUST_RUNS} perturbed episodes rate each gait tried (crutch placement "
            "1 cm, slope +-2 deg, friction 0.7-0.9, mass +-10 %); 1: one ideal episode",
        )  # fmt: skip
        self.certify_runs = gui.add_text(
            "certify runs", f"{CERTIFY_RUNS}",
            hint=f"0-{MAX_RUNS} perturbed 10-step episodes certify the learned gait (95 % must "
            "walk all 10); 0: not certified",
        )  # fmt: skip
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
                job_view.NO_CURVE,
                ({"label": "update"}, {"label": label, "stroke": f"rgb{colour}"}),
                title=label,
                scales={"x": {"time": False}},  # x is the update index, not a date
                aspect=2.5,
            )
            for key, label, colour in job_view.CURVES
        }
        self.play_best = gui.add_button("Play best gait so far", disabled=True)
        self.save = gui.add_button("Save as profile", disabled=True)
        self._lock = threading.Lock()
        self.job_id: int | None = None
        self.job_events: list[dict[str, Any]] = []
        self._running = False
        self._starting = False  # a job being launched or resumed by this tab
        self._watch: object | None = None  # the current following of a job (``_follow``)
        self._resumable: Job | None = None  # an interrupted job of the patient, to resume
        for button, action in ((self.start, self._start), (self.cancel, self._cancel),
                               (self.resume, self._resume), (self.play_best, self._play_best),
                               (self.save, self._save_profile)):  # fmt: skip
            button.on_click(tab.act(action))
        for box in (self.n_rollouts, self.lam, self.sigma_k, self.sigma_t, self.n_updates):
            box.on_update(tab.touches.note)  # these too can overtake an episode control

    # -- starting, cancelling, resuming --------------------------------------------------------

    def learn_spec(self, row: PatientRow, gait: EpisodeParams) -> LearnSpec:
        """The job the controls describe for ``row``, from ``gait`` (the gait controls'
        request) and the settings typed here (``ValueError`` naming what is wrong)."""
        if gait.n_steps > MAX_EPISODE_STEPS:  # the page plays longer episodes than a job walks
            raise ValueError(
                f"a learning job walks at most {MAX_EPISODE_STEPS} steps per episode; "
                f"set steps N to {MAX_EPISODE_STEPS} or fewer"
            )
        lam = typed_number(self.lam, "lambda", 0.0, MAX_LAMBDA, low_open=True)
        rollouts = typed_number(self.n_rollouts, "rollouts K", *ROLLOUTS_RANGE, integer=True)
        updates = typed_number(self.n_updates, "updates", 1, MAX_UPDATES, integer=True)
        runs = typed_number(self.robust_runs, "robust runs M", 1, MAX_ROBUST_RUNS, integer=True)
        certify = typed_number(self.certify_runs, "certify runs", 0, MAX_RUNS, integer=True)
        sigma = [typed_number(self.sigma_k, "sigma k", 0.0, MAX_SIGMA),
                 typed_number(self.sigma_t, "sigma t (m)", 0.0, MAX_SIGMA)]  # fmt: skip
        params = requested(
            LearnParams, k0=gait.k, t0=gait.t, slope_deg=gait.slope_deg, n_steps=gait.n_steps,
            n_rollouts=int(rollouts), n_updates=int(updates), sigma=sigma, lam=lam,
            weights=gait.weights, cost_form=gait.cost_form, robust_runs=int(runs),
            certify_runs=int(certify),
        )  # fmt: skip
        return learn_spec(params, row.body())

    def _start(self) -> None:
        row = self._patient()
        if row is None:
            self._tab.notify("No patient", "Learning needs a patient of yours in the database: "
                             "add one under New patient first.", error=True)  # fmt: skip
            return
        try:
            gait = self._gait()
            spec = self.learn_spec(row, gait)
        except ValueError as exc:
            self._tab.notify("Cannot start learning", str(exc), error=True)
            return
        if gait.fixed_step_m is not None:
            # The baseline has no parameter to learn: say so rather than learn silently
            # something other than what the page shows.
            self._tab.notify(
                "Learning k and t",
                "PI² learns the CoM-following goal's k and t from the sliders' values; the "
                "fixed-step baseline takes no part in learning.",
            )
        with self._lock:  # a second click before Start is disabled in the browser
            if self._running or self._starting:
                return
            self._starting = True
        try:
            job = launch(self._tab.ctx.db, self._tab.ctx.jobs, self._tab.user, spec, row.id)
            self._follow(job.id)
        except (QueueFull, Stopped) as exc:
            self._tab.refused(exc)
        except SessionsError as exc:
            self._tab.notify("Cannot start learning", str(exc), error=True)
        finally:
            with self._lock:
                self._starting = False

    def _cancel(self) -> None:
        # A waiting job is cancelled at once, and its end event says so.
        if self.job_id is None:
            return
        try:
            outcome = self._tab.ctx.jobs.cancel(self.job_id)
        except DATABASE_UNAVAILABLE:  # a repeated cancel of a job ended during an outage
            self._tab.notify("Cancel not recorded yet", "the database is unreachable; it is "
                             "recorded when the database is back", error=True)  # fmt: skip
            return
        if outcome == "requested":
            self.job_text.content = f"job {self.job_id}: cancelling after this update…"

    def _offer_resume(self, job: Job) -> None:
        with self._lock:
            self._resumable = job
        self.job_text.content = (
            f"job {job.id}: interrupted ({job.error or 'the server stopped'}); "
            "Resume job continues it from its last completed update"
        )
        self.resume.visible = True

    def _resume(self) -> None:
        with self._lock:
            job, self._resumable = self._resumable, None
        if job is None:
            return
        self.resume.visible = False
        with self._lock:
            self._starting = True
        try:
            self._follow(resume(self._tab.ctx.db, self._tab.ctx.jobs, job).id)
        except (QueueFull, Stopped) as exc:
            self._tab.refused(exc)
            self._offer_resume(job)
        except SessionsError as exc:  # resumed elsewhere meanwhile, another science version
            self._tab.notify("Not resumed", str(exc), error=True)
        except BaseException:
            self._offer_resume(job)  # e.g. the database went away: it can be tried again
            raise
        finally:
            with self._lock:
                self._starting = False

    # -- the job followed ----------------------------------------------------------------------

    def job_queued(self, job_id: int) -> None:
        """A job was queued anywhere (this page, another tab, the REST API): follow it if it
        is for the patient shown here and this user may see it."""
        if self._tab.closed() or job_id == self.job_id:
            return
        threading.Thread(target=self._maybe_follow, args=(job_id,), daemon=True).start()

    def _maybe_follow(self, job_id: int) -> None:
        try:
            if not self._tab.still_signed_in():  # a revoked tab is shown nothing new
                return
            job = job_store.get_job(self._tab.ctx.db, self._tab.user, job_id)
        except DATABASE_UNAVAILABLE:  # the job is followed on the next page open
            return
        with self._tab.patient_change:  # the patient checked is the one still shown
            row = self._patient()
            if job is None or row is None or job.patient_id != row.id:
                return
            with self._lock:  # this tab's own job (being started or resumed here) is followed
                own = job_id == self.job_id or self._starting
                running = self._running
            if own:
                return
            if running:  # the job shown goes on being shown (and cancellable) here
                self._tab.notify(
                    "Another learning job",
                    f"job {job_id} was queued for {row.code} too (another tab or a script); "
                    f"job {self.job_id} stays shown here",
                )
                return
            self._follow(job_id)

    def follow_active_job(self) -> None:
        """On opening (or switching patient), pick up a job already running for the patient."""
        row = self._patient()
        if row is None:
            return
        db, user, jobs = self._tab.ctx.db, self._tab.user, self._tab.ctx.jobs
        # Not the patient's finished jobs, however many. Queued ones are read first: a job
        # that starts between the two reads is then in one of them.
        found = {
            status: job_store.list_jobs(
                db, user, status=status, patient_id=row.id, history=False
            )  # fmt: skip
            for status in ("queued", "running")
        }
        for job in found["running"] + found["queued"]:
            if jobs.active(job.id):
                self._follow(job.id)
                return
        # None runs: the patient's newest job, if a server stop interrupted it, can go on
        # from here (not an older one: the clinician has moved on since).
        stopped = job_store.list_jobs(
            db, user, status="interrupted", patient_id=row.id, history=False
        )
        if stopped and not job_store.list_jobs(
            db, user, patient_id=row.id, after_id=stopped[-1].id, limit=1, history=False
        ):
            self._offer_resume(stopped[-1])

    def _follow(self, job_id: int) -> None:
        with self._lock:
            if job_id == self.job_id:
                return
            self.job_id = job_id
            self.job_events = []
            self._running = True
            self._resumable = None
            # This following's own: a relay of an earlier following of the same job (the
            # patient chosen away and back) replays every event, and must show none.
            watch = self._watch = object()
        self.resume.visible = False
        self.job_text.content = f"job {job_id}: queued"
        self._reset(running=True)
        if not self._tab.ctx.jobs.watch(job_id, lambda e: self._event(watch, job_id, e)):
            self.job_text.content = f"job {job_id}: already finished"
            self._ended()

    def unfollow(self) -> None:
        """Show no job (the patient changed): the job itself runs on."""
        with self._lock:
            self.job_id = None
            self.job_events = []
            self._running = False
            self._resumable = None
            self._watch = None
        self.resume.visible = False
        self.job_text.content = "no learning job"
        self._reset(running=False)

    def _reset(self, running: bool) -> None:
        self.progress.value = 0.0
        self.cancel.disabled = not running
        self.start.disabled = running  # one job per tab at a time: a second would orphan it
        self.save.disabled = True
        self.play_best.disabled = True
        for plot in self.curves.values():
            plot.data = job_view.NO_CURVE

    def _ended(self, job_id: int | None = None) -> bool:
        """The followed job (``job_id``, if given) has ended; False if another is followed
        by now (its panel is left alone)."""
        with self._lock:
            if job_id is not None and job_id != self.job_id:
                return False
            self._running = False
        self.cancel.disabled = True
        self.start.disabled = False
        return True

    def _event(self, watch: object, job_id: int, event: dict[str, Any]) -> None:
        with self._lock:
            current = watch is self._watch
        if not current or self._tab.closed():
            return
        try:
            self._show_event(job_id, event)
        except Exception:  # the relay thread must live on to deliver the end
            log.exception("showing an event of job %s failed", job_id)

    def _show_event(self, job_id: int, event: dict[str, Any]) -> None:
        if job_id != self.job_id:
            return
        if event["type"] == "update":
            with self._lock:
                self.job_events.append(event)
                updates = self._updates()
            for key, plot in self.curves.items():
                plot.data = job_view.curve(updates, key)
            self.progress.value = 100.0 * min(1.0, (event["index"] + 1) / (event["n_updates"] + 1))
            self.job_text.content = job_view.update_line(job_id, event)
            self.play_best.disabled = False
            self._updated()
        elif event["type"] == "started":
            with self._lock:
                done = len(self._updates())
            self.job_text.content = job_view.start_line(job_id, done)
        elif event["type"] == "end":
            if not self._ended(job_id):
                return
            # The best evaluated gait is what saves (a stopped job's best so far), unless
            # it fell (``save_job`` refuses it).
            best = self._best_update()
            self.save.disabled = not (
                event["status"] in job_view.ENDED and job_view.walked_all(best)
            )
            if event["status"] == "succeeded":
                self.progress.value = 100.0
            self.job_text.content = job_view.end_line(job_id, event, best)

    # -- the job's gaits -----------------------------------------------------------------------

    def _updates(self) -> list[dict[str, Any]]:
        """The followed job's update events so far (the caller holds the lock)."""
        return [e for e in self.job_events if e["type"] == "update"]

    def _best_update(self) -> dict[str, Any] | None:
        """The followed job's update event whose evaluation cost least so far."""
        with self._lock:
            updates = self._updates()
        return job_store.best_update(updates, cost=lambda e: e["cost"])

    def path(self) -> list[KT]:
        """The [k, t] each update of the followed job evaluated, in order."""
        with self._lock:
            return [tuple(e["theta"]) for e in self._updates()]

    def best_theta(self) -> KT | None:
        """The evaluated [k, t] with the lowest cost so far in the followed job."""
        best = self._best_update()
        if best is None:
            return None
        return float(best["theta"][0]), float(best["theta"][1])

    def _play_best(self) -> None:
        theta = self.best_theta()
        if theta is not None:
            self._play(theta)

    def _save_profile(self) -> None:
        row, job_id = self._patient(), self.job_id
        if job_id is None or row is None:
            return
        try:
            job = job_store.get_job(self._tab.ctx.db, self._tab.user, job_id)
            if job is None or job.patient_id != row.id:  # never another patient's gait
                self._tab.notify("Not saved", f"job {job_id} is not {row.code}'s", error=True)
                return
            p = profile_store.save_job(self._tab.ctx.db, self._tab.user, job_id)
        except SessionsError as exc:
            self._tab.notify("Not saved", str(exc), error=True)
            return
        self.save.disabled = True  # once: a second click would store the same gait again
        self._tab.notify("Profile saved", f"version {p.version} of {row.code}'s profile, active")
        self.job_text.content += f" — saved as profile version {p.version}"
        self._saved(p.version)
