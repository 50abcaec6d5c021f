"""The episode shown: walked on the tab's own thread (``web.episodes``), played as its frames
stream in (``web.playback``), its status line, and the Playback folder's speed, pause, go to
step and lighting."""

from __future__ import annotations

import time
from collections.abc import Callable

from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.patient import Patient
from exogait.web.episodes import EpisodeWorker
from exogait.web.panels.steps import episode_summary
from exogait.web.panels.tab import Tab
from exogait.web.playback import Player, Track
from exogait.web.scene import HehaScene

SPEEDS = ("0.25x", "0.5x", "1x", "2x")


class PlaybackPanel:
    """Walks what ``walk`` is given, newest first, and plays it in ``scene`` (built by the
    caller before any control, then owned here). ``on_done(spec, result)`` runs after an
    episode finished and is shown; ``on_none()`` when the controls describe no episode."""

    def __init__(
        self,
        tab: Tab,
        scene: HehaScene,
        on_done: Callable[[EpisodeSpec, EpisodeResult], None],
        on_none: Callable[[], None],
    ) -> None:
        self._tab, self.scene, self._on_done, self._on_none = tab, scene, on_done, on_none
        self.result: EpisodeResult | None = None
        self.last_change_at: float | None = None
        self.latencies_s: list[float] = []  # control change to first frame (``bench web``)
        self.player = Player(self._show)
        self.player.on_first_frame = self._first_frame
        self.episodes = EpisodeWorker(self._started, self._done, self._failed)
        gui = tab.client.gui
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
        self.speed.on_update(lambda _e: self.player.set_speed(float(self.speed.value[:-1])))
        self.paused.on_update(lambda _e: self.player.set_paused(self.paused.value))
        self.detailed.on_update(lambda _e: self.scene.set_lighting(self.detailed.value))
        self.go_step.on_update(lambda _e: self._seek_step(int(self.go_step.value) - 1))
        for control in (self.speed, self.paused, self.detailed, self.go_step):
            control.on_update(tab.touches.note)  # these too can overtake an episode control

    def show_body(self, body: Patient, slope_deg: float) -> None:
        """Draw ``body`` (another patient's), on the slope shown, if it is not drawn yet."""
        if body != self.scene.patient:
            self.scene = HehaScene(self._tab.client, body, slope_deg, self.detailed.value)

    # -- episodes ----------------------------------------------------------------------------

    def walk(self, spec: EpisodeSpec) -> None:
        """Walk ``spec`` now (abandoning one in progress)."""
        self.last_change_at = time.perf_counter()
        self.status.content = "simulating…"
        self.episodes.request(spec)

    def cannot_walk(self, why: str) -> None:
        """The controls describe no episode: say why, and play the last one no more."""
        self.status.content = f"**Cannot walk:** {why}"
        self._on_none()
        self.episodes.abandon()  # the last episode is not these controls' any more
        self.player.clear()

    def _started(self, spec: EpisodeSpec, track: Track) -> None:
        if abs(spec.slope_deg - self.scene.slope_deg) > 1e-9:
            self.scene.set_slope(spec.slope_deg)
        self.player.play(track)

    def _first_frame(self, _track: Track) -> None:
        if self.last_change_at is not None:
            self.latencies_s.append(time.perf_counter() - self.last_change_at)
            self.last_change_at = None

    def _done(self, spec: EpisodeSpec, result: EpisodeResult) -> None:
        self.result = result
        self.player.play(Track.of(result), at_s=self.player.now_s())
        self.status.content = episode_summary(result)
        self.go_step.max = max(len(result.steps), 1)
        self._on_done(spec, result)

    def _failed(self, _spec: EpisodeSpec, message: str) -> None:
        self.status.content = f"**The episode failed:** {message}"

    # -- playback ----------------------------------------------------------------------------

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

    def close(self) -> None:
        self.episodes.close()
        self.player.close()
