"""The study's episode experiments, each a pure function over a ``walk`` callable (a batch of
``EpisodeSpec`` in, their ``EpisodeResult`` in the same order out, like ``EpisodePool.walk``),
so that whatever walks the episodes (a local pool, a cluster) plugs in: Fig. 7's learned gait
against fixed steps, Table 3's learned gait per slope, and the cost landscape's grid. Each
answers its CSV's rows (``tables``' columns); each walks its episodes in one batch."""

from __future__ import annotations

import math

import numpy as np

from exogait.models.cost import EQ7_WEIGHTS
from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.landscape import LandscapeSpec, Walk
from exogait.models.learning import Learner
from exogait.models.patient import Patient
from exogait.server.reproduce.settings import (
    FIXED_STEPS_M,
    LEARN_SLOPE_DEG,
    PAPER_THETA,
    SLOPES_DEG,
    Settings,
)


def episode(
    patient: Patient,
    slope_deg: float,
    n_steps: int,
    k: float = PAPER_THETA[0],
    t: float = PAPER_THETA[1],
    fixed_step_m: float | None = None,
) -> EpisodeSpec:
    """An unrecorded episode (the study needs its metrics only); the paper's [k, t] unless
    given."""
    return EpisodeSpec(
        k=float(k),
        t=float(t),
        slope_deg=slope_deg,
        n_steps=n_steps,
        fixed_step_m=fixed_step_m,
        patient=patient,
        # the paper's eq. (7): what its tables and figures rate
        weights=EQ7_WEIGHTS,
        cost_form="normalised",
        record=False,
    )


def _finite(x: float) -> float | None:
    """A mean over no stable step is NaN: no value, an empty cell."""
    return float(x) if math.isfinite(x) else None


def _mean_step(result: EpisodeResult) -> float | None:
    return float(np.mean([s.g_m for s in result.steps])) if result.steps else None


def _mean_z(result: EpisodeResult) -> float | None:
    return float(np.mean([s.z_com_m for s in result.steps])) if result.steps else None


def fig7_rows(
    walk: Walk, patient: Patient, n_steps: int, learned: tuple[float, float]
) -> list[list[object]]:
    """Fig. 7 on 12 degrees: the ``learned`` [k, t], each fixed step, then the paper's
    [1.53, 0.13] for reference (``FIG7_COLUMNS``)."""
    specs = [("learned (case 1)", "learned", episode(patient, 12.0, n_steps, *learned))]
    specs += [
        (f"fixed {g:.2f} m", "fixed", episode(patient, 12.0, n_steps, fixed_step_m=g))
        for g in FIXED_STEPS_M
    ]
    specs.append(("paper's [1.53, 0.13]", "paper theta", episode(patient, 12.0, n_steps)))
    rows: list[list[object]] = []
    for (label, kind, spec), res in zip(specs, walk([s for _, _, s in specs]), strict=True):
        fixed_g = spec.fixed_step_m
        rows.append(
            [label, kind, None if fixed_g is not None else spec.k,
             None if fixed_g is not None else spec.t, fixed_g, spec.slope_deg, n_steps, res.m,
             _finite(res.mean_crutch_load_n), _finite(res.mean_pitch_variance_deg2),
             _mean_step(res), res.cost, res.fall or ""]
        )  # fmt: skip
    return rows


def table3_rows(
    walk: Walk, patient: Patient, n_steps: int, learners: dict[float, Learner]
) -> list[list[object]]:
    """Table 3: per slope of ``SLOPES_DEG``, the gait its learner (``learners[slope]``)
    learned, and the paper's [1.53, 0.13] on the same slope (``TABLE3_COLUMNS``)."""
    specs = []
    for slope in SLOPES_DEG:
        theta = learners[slope].result.theta
        specs += [episode(patient, slope, n_steps, *theta), episode(patient, slope, n_steps)]
    results = walk(specs)
    rows: list[list[object]] = []
    for j, slope in enumerate(SLOPES_DEG):
        learner = learners[slope]
        res, ref = results[2 * j], results[2 * j + 1]
        theta = learner.result.theta
        rows.append(
            [slope, learner.spec.k0, learner.spec.t0, learner.spec.n_steps,
             learner.history[-1].index, learner.stop_reason, theta[0], theta[1], n_steps, res.m,
             _finite(res.mean_crutch_load_n), _finite(res.mean_pitch_variance_deg2),
             _mean_step(res), res.cost, res.fall or "", ref.m, _finite(ref.mean_crutch_load_n)]
        )  # fmt: skip
    return rows


def landscape_rows(walk: Walk, patient: Patient, settings: Settings) -> list[list[object]]:
    """The cost landscape on 12 degrees: one ``grid_steps`` episode per (k, t) of the grid,
    t outer and k inner, as ``models.landscape`` orders its cells (``LANDSCAPE_COLUMNS``)."""
    grid = LandscapeSpec(
        episode(patient, LEARN_SLOPE_DEG, settings.grid_steps), settings.grid_k, settings.grid_t
    )
    cells = grid.cells()
    return [
        [spec.k, spec.t, settings.grid_steps, res.m, res.cost, _finite(res.mean_crutch_load_n),
         _finite(res.mean_pitch_variance_deg2), _mean_step(res), _mean_z(res), res.fall or ""]
        for spec, res in zip(cells, walk(cells), strict=True)
    ]  # fmt: skip
