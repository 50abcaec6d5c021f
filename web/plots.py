"""Pictures for the live view: the cost landscape heatmap with the PI^2 path (matplotlib)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from exogait.models.landscape import Landscape, LandscapeSpec, cell_edges


def steps_on_slope(spec: LandscapeSpec) -> str:
    """The episodes of a landscape's cells, as "6 steps on 12 deg"."""
    n = spec.base.n_steps
    return f"{n} step{'s' if n != 1 else ''} on {spec.base.slope_deg:g} deg"


def landscape_title(spec: LandscapeSpec) -> str:
    return f"cost, {steps_on_slope(spec)} (grey: fell, darker grey: costlier)"


def landscape_image(
    landscape: Landscape,
    path: Sequence[tuple[float, float]] = (),
    current: tuple[float, float] | None = None,
    best: tuple[float, float] | None = None,
    size_px: tuple[int, int] = (560, 440),
) -> np.ndarray:
    """RGB image (h, w, 3) of the cost over the (k, t) grid: cells that walked all N steps on
    one colour scale, cells that fell in grey (darker grey: costlier, mostly sooner); the PI^2
    path, its best gait so far (what "Save as profile" saves) and the current gait on top."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    spec = landscape.spec
    k_edges, t_edges = cell_edges(spec.ks), cell_edges(spec.ts)
    dpi = 100
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)  # drawn off-screen, whatever pyplot's backend
    ax = fig.add_subplot()
    done = landscape.completed
    walked = np.ma.masked_where(~done, landscape.cost)
    fell = np.ma.masked_where(done, landscape.cost)
    if walked.count():
        mesh = ax.pcolormesh(k_edges, t_edges, walked, cmap="viridis", shading="flat")
        fig.colorbar(mesh, ax=ax, label="cost R (walked all N steps)", pad=0.01)
    if fell.count():
        ax.pcolormesh(k_edges, t_edges, fell, cmap="Greys", shading="flat", alpha=0.8)
    if len(path):
        p = np.array(path)
        ax.plot(p[:, 0], p[:, 1], "-o", color="r", ms=3, lw=1.2, label="PI² path")
    if best is not None:
        ax.plot(*best, "*", color="r", ms=12, mec="k", label="best so far")
    if current is not None:
        ax.plot(*current, "P", color="w", mec="k", ms=10, label="current gait")
    ax.set_xlabel("k")
    ax.set_ylabel("t (m)")
    ax.set_title(landscape_title(spec), fontsize=9)
    if len(path) or current is not None or best is not None:
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return rgba[:, :, :3].copy()
