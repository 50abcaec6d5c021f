"""The patient's profile: its versions (one chosen is put on the gait controls), making one
active, saving the controls as a new version, and downloading a version's gait cycle.

Its rows sit above the gait controls and its two buttons below them, where they act on what
is set there: the panel builds the rows when made and the buttons in ``add_buttons``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from exogait.models.episode import EpisodeSpec
from exogait.sessions import SessionsError, exports
from exogait.sessions import profiles as profile_store
from exogait.sessions.stamp import made_by, science_stamp
from exogait.sessions.tables import Patient as PatientRow
from exogait.sessions.tables import Profile
from exogait.web.background import TabWalk, failure_text
from exogait.web.panels.controls import Shown
from exogait.web.panels.job_view import walked_words
from exogait.web.panels.tab import Tab

log = logging.getLogger("exogait.web")

NO_PROFILE = "none saved yet"


def version_label(profile: Profile) -> str:
    """A version as the dropdown offers it."""
    active = ", active" if profile.is_active else ""
    return (
        f"v{profile.version}{active}: k {profile.k:.2f}, t {profile.t:.3f} m, "
        f"{profile.slope_deg:g} deg ({profile.created_at:%Y-%m-%d})"
    )


def certified(profile: Profile) -> bool:
    """Whether the version's gait passed the certification of the job it was learned by."""
    c = (profile.gait or {}).get("certification")
    return bool(c and c.get("passed"))


def certification_of(profile: Profile) -> str:
    """The version's certification, in words."""
    c = (profile.gait or {}).get("certification")
    if not c:
        return "**not certified** (saved from settings, or by a job that certified none)"
    verdict = "certified" if c["passed"] else "**failed its certification**"
    return f"{verdict}: {walked_words(c)}"


def profile_line(profile: Profile, what: str, notes: tuple[str, ...]) -> str:
    """The line under the dropdown: the version shown, what was done with it, and notes."""
    state = "active" if profile.is_active else "not the active one"
    line = (
        f"profile version {profile.version} ({state}, "
        f"{profile.created_at:%Y-%m-%d %H:%M} UTC): {what}"
    )
    line += f"; {certification_of(profile)}"
    if profile.stamp != science_stamp():
        line += (
            f". **Saved under another version of the science** ({made_by(profile.stamp)}): "
            "check that its gait still walks as it did"
        )
    return line + "".join(f"; {note}" for note in notes)


class ProfilePanel:
    """The profile rows. ``patient()`` is the patient shown (None: the demo body, which has
    no profile); ``put(profile)`` puts a version's gait on the gait controls;
    ``on_chosen()`` runs after the clinician chose another version (the tab walks it)."""

    def __init__(
        self,
        tab: Tab,
        patient: Callable[[], PatientRow | None],
        put: Callable[[Profile], Shown],
        on_chosen: Callable[[], None],
    ) -> None:
        self._tab, self._patient, self._put, self._on_chosen = tab, patient, put, on_chosen
        gui = tab.client.gui
        self.versions = gui.add_dropdown("profile", (NO_PROFILE,), initial_value=NO_PROFILE)
        self.make_active = gui.add_button("Make this version active", disabled=True)
        self.text = gui.add_markdown("")
        self._choosing = False  # the dropdown being set here, not by the clinician
        self._profile: Profile | None = None  # the version shown
        # The shown version's line: the version, what was done, and the controls' values.
        self._shown: tuple[Profile, str, Shown] | None = None
        self._labels: dict[str, int] = {}
        self._warned: tuple[int, str] | None = None  # the uncertified export warned of
        self.versions.on_update(tab.act(self._chosen))
        self.make_active.on_click(tab.act(self._activate))

    def add_buttons(self, episode_spec: Callable[[], EpisodeSpec]) -> None:
        """ "Save settings as profile" (the episode ``episode_spec()`` describes, as set on
        the controls) and "Download gait cycle (CSV)" (the version shown)."""
        self._episode_spec = episode_spec
        gui = self._tab.client.gui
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
        self.export_walk = TabWalk(self.download, "export", closed=self._tab.closed)
        self.save_settings.on_click(self._tab.act(self._save_settings))
        self.download.on_click(self._tab.act(self._download_cycle))

    # -- the version shown -------------------------------------------------------------------

    def load(self, version: int | None = None, what: str = "loaded") -> None:
        """Put a version of the patient's profile on the controls, the active one unless
        ``version``: the gait a clinician saved is the one they find when they come back.
        Without one the controls stay as they are."""
        row = self._patient()
        try:
            db, user = self._tab.ctx.db, self._tab.user
            versions = profile_store.list_versions(db, user, row.id) if row else []
        except SessionsError as exc:  # e.g. the patient was deleted since the list was read
            versions, error = [], f"**No profile:** {exc}"
        else:
            error = "no saved profile" if row else ""
        wanted = [p for p in versions if (p.version == version if version else p.is_active)]
        profile = self._profile = wanted[0] if wanted else None
        self._labels = {version_label(p): p.version for p in reversed(versions)}
        self._choosing = True
        try:
            self.versions.options = tuple(self._labels) or (NO_PROFILE,)
            self.versions.value = version_label(profile) if profile else NO_PROFILE
        finally:
            self._choosing = False
        self.make_active.disabled = profile is None or profile.is_active
        if profile is None:
            self._shown = None
            self.text.content = error
            return
        self._shown = (profile, what, self._put(profile))
        self.show_line()

    def show_line(self) -> None:
        """The shown version's line, saying so once the controls have moved from it: the
        download exports the version, not the controls."""
        if self._shown is None:
            return
        profile, what, shown = self._shown
        line = profile_line(profile, what, shown.notes)
        if not shown.still_shown():
            line += (
                ". **The controls have moved from it**: Download exports this version; "
                "Save settings saves the controls"
            )
        self.text.content = line

    def _chosen(self) -> None:
        if self._choosing or self.versions.value not in self._labels:
            return
        self.load(self._labels[self.versions.value])
        self._on_chosen()

    def _activate(self) -> None:
        row, shown = self._patient(), self._profile
        if row is None or shown is None:
            return
        try:
            p = profile_store.activate(self._tab.ctx.db, self._tab.user, row.id, shown.version)
        except SessionsError as exc:
            self._tab.notify("Not activated", str(exc), error=True)
            return
        self._tab.notify("Profile activated", f"version {p.version} of {row.code}'s profile")
        self.load(p.version, "made active")

    # -- the buttons -------------------------------------------------------------------------

    def _save_settings(self) -> None:
        row = self._patient()
        if row is None:
            self._tab.notify(
                "Not saved", "the demo patient has no profile: add a patient first", True
            )
            return
        try:
            spec = self._episode_spec()
            p = profile_store.create_version(
                self._tab.ctx.db,
                self._tab.user,
                row.id,
                k=spec.k,
                t=spec.t,
                slope_deg=spec.slope_deg,
                weights=spec.weights,
                gait={
                    "n_steps": spec.n_steps,
                    "fixed_step_m": spec.fixed_step_m,
                    "cost_form": spec.cost_form,
                },
            )
        except (SessionsError, ValueError) as exc:
            self._tab.notify("Not saved", str(exc), error=True)
            return
        self._tab.notify("Profile saved", f"version {p.version} of {row.code}'s profile, active")
        self.load(p.version, "saved from these settings")

    def _download_cycle(self) -> None:
        """The shown profile version's gait cycle as CSV, walked on the job runner (as the
        REST API walks it)."""
        row, profile = self._patient(), self._profile
        if row is None or profile is None:
            why = "save one first" if row else "the demo patient has none: add a patient first"
            self._tab.notify("Not exported", f"only a saved profile is exported: {why}", True)
            return
        if not certified(profile) and self._warned != (profile.id, "csv"):
            self._warned = (profile.id, "csv")
            self._tab.notify(
                "Not certified: not exported yet",
                f"version {profile.version}'s gait is {certification_of(profile)}. Certify it "
                "(Certify, or a learning job) before it goes on a device; Download again to "
                "export it anyway.",
                error=True,
            )
            return
        self._warned = None
        tab = self._tab

        def work() -> None:
            try:
                body = row.body()
                spec = exports.profile_cycle_spec(profile, body)
                cycle = exports.exportable_cycle(tab.ctx.jobs.walk([spec])[0], profile)
                profile_store.record_export(
                    tab.ctx.db, tab.user, profile.id, "csv", exports.walked_for(body)
                )
                name = f"{row.code}_profile_v{profile.version}_gait_cycle.csv"
                tab.client.send_file_download(
                    name, exports.cycle_csv(cycle).encode(), save_immediately=True
                )
            except exports.UnstableCycle as exc:
                tab.notify("Not exported", str(exc), error=True)
            except Exception as exc:
                log.exception("gait cycle export failed")
                tab.notify("Not exported", failure_text(exc), error=True)

        self.export_walk.start(lambda: None, work)  # one at a time: each export is logged
