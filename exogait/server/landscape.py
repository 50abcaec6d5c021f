"""The cost landscape: the cost of eq. (7) over a (k, t) grid, walked by the job runner, cached.

The live view draws it as a heatmap under the PI^2 path. One landscape is one episode per grid
cell on the shared pool (beside any learning job); the same settings are computed once, kept
in the database (``sessions.landscapes``, found again after a restart by the same version of
the science only) and served from an in-memory cache.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exogait.models.episode import EpisodeSpec
from exogait.server.jobs import JobQueue
from exogait.sessions import Database
from exogait.sessions import landscapes as landscape_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.stamp import science_stamp

log = logging.getLogger("exogait.landscape")

K_RANGE = (0.6, 2.2)
T_RANGE_M = (-0.25, 0.35)
"""The paper's region: k 0.6-2.2 and t -0.25-0.35 m hold its four Table 2 starts and its
optimum [1.53, 0.13] (the live view's landscape and ``exogait reproduce`` grid both)."""


def grid_axis(bounds: tuple[float, float], n: int) -> tuple[float, ...]:
    """``n`` evenly spaced values from ``bounds[0]`` to ``bounds[1]``, rounded to 1e-6."""
    return tuple(float(x) for x in np.round(np.linspace(bounds[0], bounds[1], n), 6))


def cell_edges(centres: Sequence[float]) -> np.ndarray:
    """The edges of the grid cells around ``centres`` (a heatmap's pcolormesh coordinates)."""
    v = np.asarray(centres, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


DEFAULT_KS = grid_axis(K_RANGE, 9)
DEFAULT_TS = grid_axis(T_RANGE_M, 13)
"""The live view's grid: 9 x 13 = 117 episodes."""
CACHE_SIZE = 32


@dataclass(frozen=True)
class LandscapeSpec:
    """A grid of (k, t) and the episode every cell walks (its k, t and recording ignored)."""

    base: EpisodeSpec
    ks: tuple[float, ...] = DEFAULT_KS
    ts: tuple[float, ...] = DEFAULT_TS

    def __post_init__(self) -> None:
        if len(self.ks) < 2 or len(self.ts) < 2:
            raise ValueError("a landscape needs at least 2 values of k and of t")
        base = dataclasses.replace(self.base, k=0.0, t=0.0, fixed_step_m=None, record=False)
        object.__setattr__(self, "base", base)

    def cells(self) -> list[EpisodeSpec]:
        """The episode of every cell, row by row (t outer, k inner)."""
        return [dataclasses.replace(self.base, k=k, t=t) for t in self.ts for k in self.ks]

    def to_dict(self) -> dict[str, Any]:
        return {"base": dataclasses.asdict(self.base), "ks": list(self.ks), "ts": list(self.ts)}

    def key(self) -> str:
        """Where the database keeps this landscape: a hash of the spec and of the stamp of
        the software walking it (another version of the science gets another key)."""
        text = json.dumps({"spec": self.to_dict(), "stamp": science_stamp()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Landscape:
    """Cost R (normalised form unless the base says otherwise) and stable steps m per cell;
    arrays are indexed [t, k]."""

    spec: LandscapeSpec
    cost: np.ndarray
    m: np.ndarray

    @property
    def completed(self) -> np.ndarray:
        """Cells whose episode walked all N steps."""
        return self.m >= self.spec.base.n_steps


def compute(
    jobs: JobQueue,
    spec: LandscapeSpec,
    on_progress: Callable[[int, int], None] | None = None,
    chunk: int = 8,
) -> Landscape:
    """Walk every cell on the job runner's pool, ``on_progress(done, total)`` after each chunk."""
    cells = spec.cells()
    cost, m = [], []
    for start in range(0, len(cells), chunk):
        for result in jobs.walk(cells[start : start + chunk]):
            cost.append(result.cost)
            m.append(result.m)
        if on_progress is not None:
            on_progress(len(cost), len(cells))
    shape = (len(spec.ts), len(spec.ks))
    return Landscape(spec, np.array(cost).reshape(shape), np.array(m).reshape(shape))


class LandscapeCache:
    """Landscapes already computed, least recently used dropped first; one computation per
    spec at a time (a second caller waits for the first one's result). With a database, a
    landscape not in memory is looked up there before it is walked, and kept there after:
    a database that cannot be reached only costs the walk (logged), never the landscape."""

    def __init__(self, jobs: JobQueue, db: Database | None = None, size: int = CACHE_SIZE) -> None:
        self.jobs = jobs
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
                key = spec.key() if self.db is not None else ""
                found = self.cached(spec) or self._stored(spec, key)
                landscape = found or compute(self.jobs, spec, on_progress)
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
