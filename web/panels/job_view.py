"""A learning job's events as the learning panel shows them: its line and its curves."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

CURVES = (
    ("cost", "cost R", (220, 50, 50)),
    ("pitch_variance_deg2", "pitch variance (deg²)", (60, 60, 220)),
    ("m", "stable steps m", (40, 150, 60)),
    ("crutch_load_n", "crutch load (N)", (230, 130, 0)),
)
"""The learning curves of the paper's Fig. 6 a-d, per update."""
NO_CURVE = (np.zeros(1), np.full(1, np.nan))
"""A curve with nothing to draw yet. Not an empty one: uPlot made with no points never sets
its x scale again, and the job's points would never be drawn."""
ENDED = ("succeeded", "cancelled", "interrupted")
"""The ends after which the job's best gait so far may be saved (not a failed job's)."""


def curve(updates: Sequence[dict[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray]:
    """One curve's points: ``key`` of each update event over its index (NaN where None)."""
    x = np.array([e["index"] for e in updates], dtype=float)
    y = np.array([np.nan if e[key] is None else e[key] for e in updates], float)
    return x, y


def walked_all(best: dict[str, Any] | None) -> bool:
    """Whether the job's best update so far walked all N steps (a fallen one is not saved)."""
    return best is not None and best["m"] >= best["n_steps"]


def update_line(job_id: int, event: dict[str, Any]) -> str:
    """An update: its index, [k, t], cost, stable steps and the time left."""
    eta = event.get("eta_s")
    k, t = event["theta"]
    return (
        f"job {job_id}: update {event['index']}/{event['n_updates']}, "
        f"[k, t] = [{k:.3f}, {t:.3f}], cost {event['cost']:.4f}, "
        f"m = {event['m']}/{event['n_steps']}"
        + (f", about {eta:.0f} s left" if eta is not None else "")
    )


def start_line(job_id: int, done: int) -> str:
    """The job started (``done``: the updates it made before, if it is a resumed job)."""
    if done:  # a resumed job: its earlier updates came first
        return f"job {job_id}: running again after its {done} earlier updates"
    return f"job {job_id}: running, waiting for its first update"


def walked_words(c: dict[str, Any]) -> str:
    """A certification's count, in words: "95 of 100 perturbed runs walked 10 of 10 (95 %
    interval 89-98 %)"."""
    low, high = c["interval"]
    n = c["n_steps"]
    return (
        f"{c['walked']} of {c['runs']} perturbed runs walked {n} of {n} "
        f"(95 % interval {100 * low:.0f}-{100 * high:.0f} %)"
    )


def certification_words(result: dict[str, Any]) -> str:
    """How a job's result was certified, in words ("" for a job that certifies nothing)."""
    c = result.get("certification")
    if c is None:
        return "; not certified" if "certification" in result else ""
    verdict = "certified" if c["passed"] else "NOT certified (no candidate passed)"
    return f"; {verdict}: {walked_words(c)}"


def end_line(job_id: int, event: dict[str, Any], best: dict[str, Any] | None) -> str:
    """The job's end: its status, and the gait Save as profile stores (``best``: the update
    that cost least), if any."""
    status = event["status"]
    walked, ended = walked_all(best), status in ENDED
    detail = f" ({event['error']})" if event.get("error") else ""
    result = event.get("result")
    if result:  # the job's best evaluated gait, what "Save as profile" stores
        k, t = result["theta"]
        detail = (
            f", learned [k, t] = [{k:.3f}, {t:.3f}] (update {result['update']}, "
            f"cost {result['evaluation']['cost']:.4f}){certification_words(result)}"
        )
    elif ended and best is not None and walked:  # stopped before its result
        k, t = best["theta"]
        detail += (
            f", best so far [k, t] = [{k:.3f}, {t:.3f}] (update {best['index']}, "
            f"cost {best['cost']:.4f}): Save as profile stores it"
        )
    if ended and best is not None and not walked:
        detail += "; its best gait fell: nothing to save"
    return f"job {job_id}: {status}{detail}"
