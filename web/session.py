"""One signed-in browser tab of the live view: its panels (``web.panels``), built and wired.

Everything here is per client (viser's ``client.gui`` and ``client.scene``), so two clinicians
in two tabs never disturb each other. The science is the models' (episodes) and the shared job
runner's (learning jobs, cost landscapes); the panels wire controls to them, each its own
task, and this module hands each panel what it needs of the others, as functions.
"""

from __future__ import annotations

import viser

from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.sessions import patients as patient_store
from exogait.sessions import signins
from exogait.web.panels.checks import ChecksPanel
from exogait.web.panels.gait import GaitPanel
from exogait.web.panels.landscape import LandscapePanel
from exogait.web.panels.learning import LearningPanel
from exogait.web.panels.patient import NewPatientForm, PatientChooser, body_of, first_shown
from exogait.web.panels.playback import PlaybackPanel
from exogait.web.panels.profile import ProfilePanel
from exogait.web.panels.steps import StepTable
from exogait.web.panels.tab import LiveContext, Tab
from exogait.web.playback import Player
from exogait.web.scene import HehaScene


class LiveSession:
    """The panels of one browser tab, in the order the page shows them."""

    def __init__(
        self, ctx: LiveContext, client: viser.ClientHandle, signed: signins.Signed
    ) -> None:
        self.user, self.signin_id = signed.user, signed.signin_id
        tab = self.tab = Tab(ctx, client, signed.user, signed.signin_id)
        rows = patient_store.list_patients(ctx.db, self.user)
        # A tab reopened, or reconnected after a server restart, shows the patient shown last.
        shown_id = signins.shown_patient(ctx.db, self.signin_id)
        # The 3-D body first: it takes longest to build, and no control waits on it.
        scene = HehaScene(client, body_of(first_shown(rows, shown_id)), 12.0)
        gui = client.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.add_markdown(f"**exogait live view** — signed in as **{self.user.name}**")
        # A panel built before another reaches it through a lambda, called only once the tab
        # has opened (``Tab.opened``), when every panel is built.
        with gui.add_folder("Patient and gait"):
            self.patient = PatientChooser(tab, rows, shown_id, on_chosen=self._patient_chosen)
            self.profile = ProfilePanel(
                tab, self.patient.row, put=lambda p: self.gait.put(p), on_chosen=self._walk_new
            )
            self.gait = GaitPanel(tab, self.patient.body, on_change=self._walk_new)
            self.profile.add_buttons(self.gait.episode_spec)
        with gui.add_folder("New patient", expand_by_default=False):
            NewPatientForm(tab, on_added=self.patient.refresh)
        with gui.add_folder("Playback"):
            self.playback = PlaybackPanel(
                tab, scene, on_done=self._walked, on_none=lambda: self.steps.clear()
            )
        with gui.add_folder("Steps"):
            self.steps = StepTable(gui)
            self.checks = ChecksPanel(tab, self.gait.episode_spec, self.patient.who)
        with gui.add_folder("Learning (PI²)"):
            self.learning = LearningPanel(
                tab, self.patient.row, self.gait.params, play=self._play, saved=self._saved,
                updated=lambda: self.landscape.redraw(),
            )  # fmt: skip
        with gui.add_folder("Cost landscape", expand_by_default=False):
            self.landscape = LandscapePanel(
                tab, self.gait.episode_spec, self.gait.kt, self.patient.who,
                path=self.learning.path, best=self.learning.best_theta,
            )  # fmt: skip
        tab.opened.set()
        ctx.jobs.add_listener(self.learning.job_queued)
        self.profile.load()
        self.learning.follow_active_job()
        self.rerun()

    # -- what the benchmark reads (``server.bench.web``) -------------------------------------

    @property
    def player(self) -> Player:
        return self.playback.player

    @property
    def result(self) -> EpisodeResult | None:
        return self.playback.result

    @property
    def latencies_s(self) -> list[float]:
        return self.playback.latencies_s

    # -- the panels' wiring ------------------------------------------------------------------

    def rerun(self) -> None:
        """Walk the episode of the current controls now (abandoning one in progress)."""
        self.checks.show()  # says so if the check shown is of other settings now
        self.profile.show_line()  # and the profile's line, if they moved from it
        try:
            spec = self.gait.episode_spec()
        except ValueError as exc:  # e.g. all three weights at zero
            self.playback.cannot_walk(str(exc))
            return
        self.playback.walk(spec)

    def _walk_new(self) -> None:
        """The gait controls changed (by hand, or a profile version chosen): walk them."""
        self.rerun()
        self.landscape.redraw_soon()  # its marker of the current gait, and whether it is theirs

    def _walked(self, spec: EpisodeSpec, result: EpisodeResult) -> None:
        self.steps.show(result)
        self.gait.show_as_used(spec)

    def _patient_chosen(self) -> None:
        """Another patient is shown (the tab's ``patient_change`` lock is held)."""
        self.playback.show_body(self.patient.body(), self.gait.slope_shown)
        # The learning panel and the landscape were the other patient's: what they hold
        # (Save as profile, Play best, Cancel) must not act on this one.
        self.learning.unfollow()
        self.landscape.forget()
        self.checks.forget()
        self.profile.load()
        self.learning.follow_active_job()
        self.rerun()

    def _play(self, theta: tuple[float, float]) -> None:
        self.gait.put_kt(theta)
        self.rerun()

    def _saved(self, version: int) -> None:
        self.profile.load(version, "saved from the learned gait")
        self.rerun()  # the learned [k, t] is on the controls now

    # -- lifetime ----------------------------------------------------------------------------

    def signed_out(self) -> None:
        """The tab's sign-in ended: stop, and show nothing of any patient any more."""
        self.close()
        self.tab.client.scene.reset()
        self.tab.client.gui.reset()
        self.tab.client.gui.add_markdown(
            "**Signed out.** This sign-in has ended (signed out, expired, or the API token was "
            "revoked or replaced). Reload the page to sign in again."
        )

    def close(self) -> None:
        self.tab.gone.set()
        self.tab.ctx.jobs.remove_listener(self.learning.job_queued)
        self.playback.close()
