"""The cost landscape: the cost of every [k, t] of a grid for the controls' episode, walked on
the job runner (cached: ``sessions.landscape_cache``), drawn with the learning job's path,
its best gait so far and the current gait on top."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import numpy as np

from exogait.models.episode import EpisodeSpec
from exogait.models.landscape import Landscape, LandscapeSpec
from exogait.web.background import TabWalk, failure_text
from exogait.web.panels.tab import Tab
from exogait.web.plots import landscape_image, steps_on_slope

log = logging.getLogger("exogait.web")

LANDSCAPE_STILL = (
    "the last patient's landscape is still being walked; Compute comes back when it ends"
)

KT = tuple[float, float]


class LandscapePanel:
    """The Cost landscape folder. ``episode_spec()`` is the controls' episode, ``current()``
    their [k, t] (``ValueError`` for none), ``who()`` the patient shown; ``path()`` and
    ``best()`` the learning job's evaluated [k, t] so far and its best."""

    def __init__(
        self,
        tab: Tab,
        episode_spec: Callable[[], EpisodeSpec],
        current: Callable[[], KT],
        who: Callable[[], str],
        path: Callable[[], list[KT]],
        best: Callable[[], KT | None],
    ) -> None:
        self._tab, self._episode_spec, self._current = tab, episode_spec, current
        self._who, self._path, self._best = who, path, best
        gui = tab.client.gui
        self.button = gui.add_button("Compute landscape")
        self.progress = gui.add_progress_bar(0.0, visible=False)
        self.text = gui.add_markdown("")
        self.image = gui.add_image(np.full((8, 8, 3), 255, dtype=np.uint8), visible=False)
        self._lock = threading.Lock()
        self._landscape: Landscape | None = None
        self._asked: object | None = None  # the request the landscape shown answers
        self._redrawing = self._redraw_again = False
        self.walk = TabWalk(self.button, "landscape", self._walk_ended, tab.closed)
        self.button.on_click(tab.act(self._compute))

    def spec(self) -> LandscapeSpec:
        return LandscapeSpec(self._episode_spec())  # it drops the fixed step and recording

    def _compute(self) -> None:
        try:
            spec = self.spec()
        except ValueError as exc:
            self._tab.notify("Cannot compute", str(exc), error=True)
            return
        asked = object()  # another patient chosen meanwhile: this one is no longer shown
        n = len(spec.ks) * len(spec.ts)

        def prepare() -> None:
            with self._lock:
                self._asked = asked
            self.progress.visible = True
            self.progress.value = 0.0
            self.text.content = f"walking {n} episodes on the job runner…"

        def current() -> bool:
            with self._lock:
                return self._asked is asked

        def progress(done: int, total: int) -> None:
            if current():
                self.progress.value = 100.0 * done / total
                self.text.content = f"walked {done}/{total} episodes…"

        def work() -> None:
            try:
                landscape = self._tab.ctx.landscapes.get(spec, progress)
                with self._lock:
                    if self._asked is not asked:
                        return
                    self._landscape = landscape
                self.redraw()
            except Exception as exc:
                log.exception("landscape failed")
                if current():
                    self.text.content = f"**The landscape failed:** {failure_text(exc)}"

        self.walk.start(prepare, work)

    def _walk_ended(self) -> None:
        self.progress.visible = False
        with self._lock:
            for_another = self._asked is None  # the patient changed while it walked
        if for_another:
            self.text.content = ""  # (it said the last patient's was still walking)

    def forget(self) -> None:
        """Another patient is shown: the landscape shown, or being walked, is the other's."""
        with self._lock:
            self._landscape = None
            self._asked = None  # one still being walked is the other patient's
        self.image.visible = False
        self.progress.visible = False
        # One still walking keeps its button disabled until it ends (``TabWalk``), whose
        # end clears this line: written so that the walk cannot end in between.
        self.walk.when_idle_or_walking(
            lambda walking: setattr(self.text, "content", LANDSCAPE_STILL if walking else "")
        )

    def redraw(self) -> None:
        """Draw the landscape shown again, with the job's path and the current gait now."""
        landscape = self._landscape
        if landscape is None:
            return
        path = self._path()
        try:
            current: KT | None = self._current()
        except ValueError:  # a number typed beyond a slider's end: no gait, no marker
            current = None
        self.image.image = landscape_image(landscape, path, current, self._best())
        self.image.visible = True
        self.text.content = self._caption(landscape.spec)

    def _caption(self, spec: LandscapeSpec) -> str:
        line = (
            f"{self._who()}: {len(spec.ks)} x {len(spec.ts)} grid, {steps_on_slope(spec)} "
            "(grey cells fell)"
        )
        try:
            same = self.spec() == spec
        except ValueError:  # the controls describe no episode (all weights zero)
            same = False
        return line if same else line + ". **Computed for other settings**: compute it again"

    def redraw_soon(self) -> None:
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
                    self.redraw()
                except Exception:
                    log.exception("landscape redraw failed")
                with self._lock:
                    if not self._redraw_again:
                        self._redrawing = False
                        return
                    self._redraw_again = False

        threading.Thread(target=work, name="exogait-landscape-redraw", daemon=True).start()
