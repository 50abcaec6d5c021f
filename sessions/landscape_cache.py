"""Cost landscapes already walked: in memory (least recently used dropped first) and in the
database (``sessions.landscapes``), found again after a restart by the same version of the
science only. The study itself is ``models.landscape``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
from collections import OrderedDict
from collections.abc import Callable

import numpy as np

from exogait.models.landscape import Landscape, LandscapeSpec, Walk, compute
from exogait.sessions import landscapes as landscape_store
from exogait.sessions.db import Database
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.stamp import science_stamp

log = logging.getLogger("exogait.landscape")

CACHE_SIZE = 32


def landscape_key(spec: LandscapeSpec) -> str:
    """Where the database keeps a landscape: a hash of its spec and of the stamp of the
    software walking it (another version of the science gets another key)."""
    text = json.dumps({"spec": spec.to_dict(), "stamp": science_stamp()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


class LandscapeCache:
    """Landscapes already computed, least recently used dropped first; one computation per
    spec at a time (a second caller waits for the first one's result). With a database, a
    landscape not in memory is looked up there before it is walked, and kept there after:
    a database that cannot be reached only costs the walk (logged), never the landscape."""

    def __init__(self, walk: Walk, db: Database | None = None, size: int = CACHE_SIZE) -> None:
        self.walk = walk
        self.db = db
        self.size = size
        self._done: OrderedDict[LandscapeSpec, Landscape] = OrderedDict()
        self._busy: dict[LandscapeSpec, threading.Lock] = {}
        self._lock = threading.Lock()

    def cached(self, spec: LandscapeSpec) -> Landscape | None:
        with self._lock:
            found = self._done.get(spec)
            if found is not None:
                self._done.move_to_end(spec)
            return found

    def get(
        self, spec: LandscapeSpec, on_progress: Callable[[int, int], None] | None = None
    ) -> Landscape:
        with self._lock:
            busy = self._busy.setdefault(spec, threading.Lock())
        try:
            with busy:
                key = landscape_key(spec) if self.db is not None else ""
                found = self.cached(spec) or self._stored(spec, key)
                landscape = found or compute(self.walk, spec, on_progress)
                if found is None:
                    self._store(landscape, key)
                with self._lock:
                    self._done[spec] = landscape
                    while len(self._done) > self.size:
                        self._done.popitem(last=False)
                return landscape
        finally:
            # The last one out drops the lock, also after a failed computation (the next
            # caller tries afresh) or a cache hit, so locks do not pile up per spec.
            with self._lock:
                if self._busy.get(spec) is busy and not busy.locked():
                    del self._busy[spec]

    def _stored(self, spec: LandscapeSpec, key: str) -> Landscape | None:
        if self.db is None:
            return None
        try:
            row = landscape_store.find_landscape(self.db, key)
        except DATABASE_UNAVAILABLE:
            log.warning("the database is unreachable: the landscape is walked afresh")
            return None
        if row is None:
            return None
        return Landscape(spec, np.array(row.cost, dtype=float), np.array(row.m, dtype=int))

    def _store(self, landscape: Landscape, key: str) -> None:
        if self.db is None:
            return
        try:
            landscape_store.save_landscape(
                self.db,
                key,
                landscape.spec.to_dict(),
                landscape.cost.tolist(),
                landscape.m.tolist(),
            )
        except DATABASE_UNAVAILABLE:
            log.warning("the database is unreachable: the landscape is kept in memory only")
        except Exception:  # e.g. a non-finite cost: shown, but not kept
            log.exception("the landscape could not be stored; it is kept in memory only")
