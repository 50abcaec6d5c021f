"""A tab's walk on the job runner beside its episodes (a certification, a cost landscape).

One at a time per tab, whichever patient the tab shows by the time it ends: each walk queues
its episodes on the pool every tab and the learning jobs share, so a tab that changed patient
while one walked must not queue another beside it.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
from typing import Protocol

from exogait.sessions.runner import WORKER_DIED

log = logging.getLogger("exogait.web")


class Button(Protocol):
    disabled: bool


class TabWalk:
    """Runs one walk at a time on a thread of its own, its button disabled from the click
    until the walk ends. The caller decides, from its own state, whether the result is still
    wanted when it comes (another patient may be shown by then); ``on_end`` runs after each
    walk, once ``walking`` is False and before another walk can start, to say so where the
    tab said it was still walking. ``closed``: the tab is gone (its controls removed), so its
    walks end without a word."""

    def __init__(
        self,
        button: Button,
        name: str,
        on_end: Callable[[], None] | None = None,
        closed: Callable[[], bool] = lambda: False,
    ) -> None:
        self.button, self.name, self.on_end, self.closed = button, name, on_end, closed
        # Held by start and by a walk's end (with on_end): a click can neither slip in
        # between the end's steps nor have its button enabled by the end of the last walk.
        self._lock = threading.Lock()
        self._walking = False

    @property
    def walking(self) -> bool:
        # A bool read, without the lock: on_end reads it while the end holds the lock.
        return self._walking

    def when_idle_or_walking(self, action: Callable[[bool], None]) -> None:
        """Run ``action(walking)`` so that no walk starts or ends meanwhile (to write a line
        that depends on it)."""
        with self._lock:
            action(self._walking)

    def start(self, prepare: Callable[[], None], work: Callable[[], None]) -> bool:
        """Claim the tab's walk, run ``prepare`` here (the caller's state for the walk, set
        before the walk can end) and ``work`` on a new thread. False, and neither run, if
        the last walk has not ended: a second click on its button before the browser showed
        it disabled, or a client that ignores that."""
        with self._lock:
            if self._walking:
                return False
            self._walking = True
            self.button.disabled = True
        try:
            prepare()
        except BaseException:
            self._end(ended=False)
            raise
        threading.Thread(target=self._run, args=(work,), name=f"exogait-{self.name}",
                         daemon=True).start()  # fmt: skip
        return True

    def _run(self, work: Callable[[], None]) -> None:
        try:
            work()
        except Exception:  # the work reports its own failures; this is a last resort
            if not self.closed():  # (a closed tab's controls refuse every write)
                log.exception("%s failed", self.name)
        finally:
            self._end()

    def _end(self, ended: bool = True) -> None:
        with self._lock:
            self._walking = False
            if self.closed():
                return
            try:
                if ended and self.on_end is not None:
                    self.on_end()
            except Exception:
                log.exception("%s: after its end", self.name)
            finally:
                self.button.disabled = False


def failure_text(exc: BaseException) -> str:
    """What a failed walk says to the clinician, who cannot act on the pool's own words."""
    if isinstance(exc, BrokenProcessPool):
        return f"{WORKER_DIED}; try again"
    if isinstance(exc, CancelledError):
        return "the episode workers were stopped (the server is stopping)"
    return str(exc) or type(exc).__name__
