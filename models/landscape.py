"""The cost landscape: the cost of eq. (7) over a (k, t) grid, one episode per cell.

The live view draws it as a heatmap under the PI^2 path and ``exogait reproduce`` walks it for
the paper's Fig. 8. This module is the study alone, over a ``walk`` callable that walks a batch
of episodes (the job runner's pool in practice); ``sessions.landscape_cache`` keeps what was
walked, in memory and in the database.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exogait.models.episode import EpisodeResult, EpisodeSpec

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


Walk = Callable[[list[EpisodeSpec]], list[EpisodeResult]]
"""Walks a batch of episodes and answers their results in order (an ``EpisodePool``'s ``walk``)."""


def compute(
    walk: Walk,
    spec: LandscapeSpec,
    on_progress: Callable[[int, int], None] | None = None,
    chunk: int = 8,
) -> Landscape:
    """Walk every cell with ``walk``, ``on_progress(done, total)`` after each chunk."""
    cells = spec.cells()
    cost, m = [], []
    for start in range(0, len(cells), chunk):
        for result in walk(cells[start : start + chunk]):
            cost.append(result.cost)
            m.append(result.m)
        if on_progress is not None:
            on_progress(len(cost), len(cells))
    shape = (len(spec.ts), len(spec.ks))
    return Landscape(spec, np.array(cost).reshape(shape), np.array(m).reshape(shape))
