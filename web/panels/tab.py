"""What the panels of one browser tab share: the server's parts, the tab's sign-in, and the
rule for every control that acts (only while the sign-in holds, the database answers and the
server serves)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import viser

from exogait.sessions import Database, signins
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.landscape_cache import LandscapeCache
from exogait.sessions.queue import JobQueue, QueueFull, Stopped
from exogait.sessions.tables import User


@dataclass
class LiveContext:
    """What every session shares: the server's database, job runner and landscape cache."""

    db: Database
    jobs: JobQueue
    landscapes: LandscapeCache


class Touches:
    """The controls the browser changed since it last agreed with the server (the gait
    panel sends the episode controls back when two or more were: ``GaitPanel.show_as_used``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._labels: set[str] = set()

    def note(self, event: Any) -> None:
        """Remember a control the browser changed (not one this session set)."""
        if event.client_id is not None:
            with self._lock:
                self._labels.add(event.target.label)

    def take(self) -> set[str]:
        """The controls changed since the last ``take``, forgotten from now."""
        with self._lock:
            labels, self._labels = self._labels, set()
        return labels


@dataclass(frozen=True)
class Tab:
    """One signed-in tab: the server's parts, its client and its sign-in, and the state every
    panel reads (the tab open or gone, the controls the browser touched)."""

    ctx: LiveContext
    client: viser.ClientHandle
    user: User
    signin_id: int
    touches: Touches = field(default_factory=Touches)
    patient_change: threading.RLock = field(default_factory=threading.RLock)
    """Held while the patient shown changes. viser runs callbacks on a pool of threads: two
    patient changes in quick succession would run at once, and the first, slower to build its
    patient's 3-D body, would put that body back after the second's, and drop the job the
    second had just followed. Held too where a job is followed for the patient shown, and
    where the patient list is re-read (whose setting of the patient re-enters it, through
    viser's callback)."""
    opened: threading.Event = field(default_factory=threading.Event)
    """Set once every panel is built: a control changed before then acts on nothing (as if
    its callback were not registered yet), since the panels it would reach may not exist."""
    gone: threading.Event = field(default_factory=threading.Event)
    """Set when the tab closes: its controls refuse every write from then on."""

    def closed(self) -> bool:
        return self.gone.is_set()

    def notify(self, title: str, body: str, error: bool = False) -> None:
        self.client.add_notification(
            title, body, auto_close_seconds=6.0, color="red" if error else "blue"
        )

    def still_signed_in(self) -> bool:
        """Whether the tab's sign-in still holds (``sessions.signins``)."""
        return signins.still_valid(self.ctx.db, self.signin_id)

    def refused(self, exc: QueueFull | Stopped) -> None:
        """The runner took no job: say why (a full queue clears; a stopped runner does not)."""
        if isinstance(exc, QueueFull):
            self.notify("Queue full", "The job queue is full; try again later.", error=True)
        else:
            self.notify("This server has stopped serving", "it is stopping, or another "
                        "server now serves its database: nothing more is done or saved here; "
                        "reload the page once it is back (an administrator restarts it)",
                        error=True)  # fmt: skip

    def act(self, action: Callable[[], None]) -> Callable[[Any], None]:
        """``action`` as a control's callback, run only while the tab's user may still act:
        a sign-in ended since the tab opened (signed out, expired, or its token revoked or
        replaced) stops it at once (the tab's websocket outlives the page request that
        checked the sign-in)."""

        def run(event: Any) -> None:
            if not self.opened.is_set():
                return
            self.touches.note(event)
            try:
                if self.ctx.jobs.stopping:  # stopping, or another server has the database
                    self.refused(Stopped())
                    return
                if not self.still_signed_in():
                    self.notify("Signed out", "this sign-in has ended (signed out, expired, or "
                                "your API token was revoked or replaced): reload the page and "
                                "sign in again", error=True)  # fmt: skip
                    return
                action()
            except DATABASE_UNAVAILABLE:  # the check, or the action's own reads and writes
                self.notify("Database unreachable", "nothing was changed; try again in a "
                            "moment", error=True)  # fmt: skip

        return run
