"""The study's figures, drawn from the tables as written (``read_tables``): Fig. 6 (learning
per update), Fig. 7 (learned gait against fixed steps) and the cost landscape with the four
learning paths. Matplotlib is imported when a figure is drawn, not with the package."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from exogait.models.gait import Z_COM_UNIT_PER_M
from exogait.models.landscape import cell_edges
from exogait.server.reproduce.settings import PAPER_STEP_M, PAPER_THETA
from exogait.server.reproduce.tables import (
    Tables,
    best_cell,
    case_label,
    cases,
    learned_row,
    num,
    ridge_z_com_m,
    stable,
)

PNG_FILES = {
    "fig6": "fig6_learning.png",
    "fig7": "fig7_fixed_vs_learned.png",
    "landscape": "landscape.png",
}


def _pyplot():
    """pyplot on the Agg backend: the study draws into files, never onto a screen."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _saved(plt, fig, path: Path) -> Path:
    """Lay ``fig`` out, write it to ``path`` and close it (a run draws several)."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _nan(x: float | None) -> float:
    """No value (an empty cell) as NaN, which matplotlib leaves out of a line."""
    return float("nan") if x is None else x


def plot_fig6(tables: Tables, path: Path) -> Path:
    """Fig. 6: (a) cost (b) pitch variance (c) stable steps (d) crutch load, per update."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    panels = [
        ("cost", "(a) cost R (normalised eq. 7)"),
        ("pitch_variance_deg2", "(b) trunk pitch variance (deg$^2$)"),
        ("stable_steps", "(c) stable steps m"),
        ("crutch_load_n", "(d) crutch load (N)"),
    ]
    n_steps = 0
    for ax, (key, title) in zip(axes.flat, panels, strict=True):
        for rows in cases(tables).values():
            x = [int(r["update"]) for r in rows]
            y = [_nan(num(r, key)) for r in rows]
            ax.plot(x, y, marker="o", ms=3, label=case_label(rows))
            n_steps = max(n_steps, int(rows[0]["n_steps"]))
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].set_yscale("log")
    axes[0, 0].set_title("(a) cost R (normalised eq. 7; log scale, > 1: fell)", fontsize=10)
    axes[1, 0].set_ylim(-0.3, n_steps + 0.3)
    from matplotlib.ticker import MaxNLocator

    for ax in axes[1]:
        ax.set_xlabel("update")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 6: learning on 12 deg from the four Table 2 starts (evaluation episodes)")
    return _saved(plt, fig, path)


def plot_fig7(tables: Tables, path: Path) -> Path:
    """Fig. 7: crutch load and stable steps, learned gait against fixed steps."""
    plt = _pyplot()
    rows = tables["fig7"]
    labels = [
        r["label"]
        .replace(" (case 1)", "\n(case 1)")
        .replace("'s ", "'s\n")
        .replace("fixed ", "fixed\n")
        for r in rows
    ]
    x = np.arange(len(rows))
    colours = [
        {"learned": "tab:green", "fixed": "tab:blue"}.get(r["kind"], "tab:gray") for r in rows
    ]
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    loads = [_nan(num(r, "crutch_load_n")) for r in rows]
    bars = a.bar(x, np.nan_to_num(loads), color=colours)
    for bar, r, load in zip(bars, rows, loads, strict=True):
        if not stable(r):
            bar.set_hatch("//")
            bar.set_alpha(0.5)
        if math.isfinite(load):
            a.annotate(
                f"{load:.0f}", (bar.get_x() + bar.get_width() / 2, load),
                ha="center", va="bottom", fontsize=7,
            )  # fmt: skip
    a.set_title("(a) mean crutch load over the stable steps (N); hatched: not stable", fontsize=10)
    b.bar(x, [int(r["stable_steps"]) for r in rows], color=colours)
    b.axhline(int(rows[0]["n_steps"]) if rows else 0, color="k", lw=0.8, ls="--")
    b.set_title("(b) stable steps m of N", fontsize=10)
    for ax in (a, b):
        ax.set_xticks(x, labels, fontsize=7)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Fig. 7: learned gait against fixed step lengths, 12 deg")
    return _saved(plt, fig, path)


def plot_landscape(tables: Tables, path: Path) -> Path:
    """Heatmap of the cost over the (k, t) grid: completed episodes on one colour scale,
    episodes that fell on another; the four learning paths and the ridge k/Z + t = g."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap, Normalize

    rows = tables["landscape"]
    ks = sorted({float(r["k"]) for r in rows})
    ts = sorted({float(r["t"]) for r in rows})
    cost = np.full((len(ts), len(ks)), np.nan)
    walked = np.zeros_like(cost, dtype=bool)
    for r in rows:
        i, j = ts.index(float(r["t"])), ks.index(float(r["k"]))
        cost[i, j] = float(r["cost"])
        walked[i, j] = stable(r)

    fig, ax = plt.subplots(figsize=(9, 7.5))
    ke, te = cell_edges(ks), cell_edges(ts)
    ok = np.ma.masked_where(~walked, cost)
    fell = np.ma.masked_where(walked, cost)
    if ok.count():
        m_ok = ax.pcolormesh(ke, te, ok, cmap="viridis", shading="flat")
        fig.colorbar(m_ok, ax=ax, label="cost R, walked all N steps (<= 2/3)", pad=0.01)
    if fell.count():
        greys = ListedColormap(plt.get_cmap("Greys")(np.linspace(0.3, 1.0, 256)))
        m_fell = ax.pcolormesh(  # light grey (fell late) to black (fell at once); never white
            ke, te, fell, cmap=greys, shading="flat",
            norm=Normalize(vmin=float(fell.min()), vmax=float(fell.max()) + 1e-9),
        )  # fmt: skip
        fig.colorbar(m_fell, ax=ax, label="cost R, fell (> 1)", pad=0.02)
    z = ridge_z_com_m(tables)
    k_line = np.linspace(min(ke[0], 0.5), max(ke[-1], 3.0), 50)
    all_k, all_t = list(ks), list(ts)
    if z is not None:
        zc = z * Z_COM_UNIT_PER_M
        best = best_cell(tables)
        ridges = [(PAPER_STEP_M, "paper's step 0.147 m", "m", "--")]
        if best is not None:
            ridges.insert(0, (num(best, "step_length_m"), "best cell's step", "c", "-"))
        for g, label, colour, style in ridges:
            ax.plot(
                k_line, g - k_line / zc, color=colour, ls=style, lw=1.2,
                label=f"ridge k/Z + t = {g:.3f} m ({label}, Z = {zc:.0f} cm)",
            )  # fmt: skip
    for n, case in enumerate(cases(tables).values()):
        k = [float(r["k"]) for r in case]
        t = [float(r["t"]) for r in case]
        all_k += k
        all_t += t
        colour = f"C{n}"
        ax.plot(k, t, "-o", color=colour, ms=3, lw=1.2, label=case_label(case))
        ax.plot(k[0], t[0], "s", color=colour, ms=8, mec="k")
        learned = learned_row(tables, case)
        ax.plot(
            num(learned, "learned_k"), num(learned, "learned_t"), "*", color=colour, ms=14,
            mec="k",
        )  # fmt: skip
    ax.plot(*PAPER_THETA, "P", color="w", mec="k", ms=11, label="paper's optimum [1.53, 0.13]")
    ax.set_xlim(min(ke[0], min(all_k) - 0.05), max(ke[-1], max(all_k) + 0.05))
    ax.set_ylim(min(te[0], min(all_t) - 0.02), max(te[-1], max(all_t) + 0.02))
    ax.set_xlabel("k")
    ax.set_ylabel("t (m)")
    n_steps = rows[0]["n_steps"] if rows else "?"
    ax.set_title(
        f"Cost landscape, {n_steps}-step episodes on 12 deg (square: start, star: learned)",
        fontsize=10,
    )
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2)
    return _saved(plt, fig, path)


PLOTS: dict[str, Callable[[Tables, Path], Path]] = {
    "fig6": plot_fig6,
    "fig7": plot_fig7,
    "landscape": plot_landscape,
}
"""Each figure's drawing, by the keys of ``PNG_FILES``."""
