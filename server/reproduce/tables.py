"""The CSV files a reproduction writes: their names and columns, how a value becomes a cell,
and reading them back (``read_tables``) with the few queries the verdicts, the figures and the
report share. Everything downstream of the experiments reads these files, not the episodes,
so anyone can recompute the verdicts and figures from the files alone."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

CSV_FILES = {
    "table2": "table2_convergence.csv",
    "fig6": "fig6_history.csv",
    "fig7": "fig7_fixed_vs_learned.csv",
    "table3": "table3_slopes.csv",
    "landscape": "landscape.csv",
}

FIG6_COLUMNS = (
    "case", "k0", "t0", "update", "k", "t", "cost", "stable_steps", "n_steps", "crutch_load_n",
    "pitch_variance_deg2", "step_length_m", "fall",
)  # fmt: skip
TABLE2_COLUMNS = (
    "case", "k0", "t0", "slope_deg", "n_steps", "max_updates", "first_stable_steps",
    "first_crutch_load_n", "learned_k", "learned_t", "learned_g_m", "learned_stable_steps",
    "learned_cost", "learned_crutch_load_n", "learned_pitch_variance_deg2", "updates_run",
    "updates_to_converge", "stop_reason",
)  # fmt: skip
FIG7_COLUMNS = (
    "label", "kind", "k", "t", "fixed_step_m", "slope_deg", "n_steps", "stable_steps",
    "crutch_load_n", "pitch_variance_deg2", "step_length_m", "cost", "fall",
)  # fmt: skip
TABLE3_COLUMNS = (
    "slope_deg", "learn_k0", "learn_t0", "learn_n_steps", "learn_updates", "learn_stop_reason",
    "learned_k", "learned_t", "n_steps", "stable_steps", "crutch_load_n", "pitch_variance_deg2",
    "step_length_m", "cost", "fall", "paper_theta_stable_steps", "paper_theta_crutch_load_n",
)  # fmt: skip
LANDSCAPE_COLUMNS = (
    "k", "t", "n_steps", "stable_steps", "cost", "crutch_load_n", "pitch_variance_deg2",
    "step_length_m", "z_com_m", "fall",
)  # fmt: skip
COLUMNS = {
    "table2": TABLE2_COLUMNS,
    "fig6": FIG6_COLUMNS,
    "fig7": FIG7_COLUMNS,
    "table3": TABLE3_COLUMNS,
    "landscape": LANDSCAPE_COLUMNS,
}
"""Each table's columns, by the keys of ``CSV_FILES``."""

Row = dict[str, str]
"""One CSV row as read back: column -> text."""
Tables = dict[str, list[Row]]
"""Every CSV as read back: table name (a key of ``CSV_FILES``) -> rows as strings."""


# --- number formatting shared by the CSVs and the report -------------------------------------


def cell(x: object) -> str:
    """A CSV cell: floats in full precision, None (no value) as empty."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "1" if x else "0"
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else ""
    return str(x)


def fmt(x: float | None, digits: int = 1, unit: str = "") -> str:
    """A number for the report and the progress lines; ``-`` for none."""
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}{unit}"


def theta_text(k: float | None, t: float | None) -> str:
    """A gait's parameters as the paper writes them, ``[k, t]``."""
    return f"[{fmt(k, 3)}, {fmt(t, 3)}]"


# --- reading them back ---------------------------------------------------------------------------


def read_tables(out_dir: Path) -> Tables:
    """Read back every CSV that ``reproduce`` wrote into ``out_dir``."""
    tables: Tables = {}
    for name, filename in CSV_FILES.items():
        with (Path(out_dir) / filename).open(newline="") as f:
            tables[name] = list(csv.DictReader(f))
    return tables


def num(row: Row, key: str) -> float | None:
    """A number cell; None when empty (no value, as ``cell`` writes it)."""
    text = row[key].strip()
    return float(text) if text else None


def integer(row: Row, key: str) -> int:
    """An integer cell (never empty)."""
    return int(row[key])


def stable(row: Row, m_key: str = "stable_steps", n_key: str = "n_steps") -> bool:
    """Whether the row's episode walked all its steps."""
    return integer(row, m_key) == integer(row, n_key)


# --- queries the verdicts, the figures and the report share ------------------------------------


def cases(tables: Tables) -> dict[str, list[Row]]:
    """The Fig. 6 history, per case."""
    out: dict[str, list[Row]] = {}
    for r in tables["fig6"]:
        out.setdefault(r["case"], []).append(r)
    return out


def learned_row(tables: Tables, case: list[Row]) -> Row:
    """The Table 2 row of a case (its Fig. 6 rows): the learned gait, ``Learner.result``."""
    return next(r for r in tables["table2"] if r["case"] == case[0]["case"])


def case_label(rows: list[Row]) -> str:
    """A case's name with its start, from its Fig. 6 rows."""
    r = rows[0]
    return f"case {r['case']} [{float(r['k0']):g}, {float(r['t0']):g}]"


def fig7_parts(tables: Tables) -> tuple[Row | None, list[Row]]:
    """Fig. 7's learned gait (None if missing) and its fixed steps."""
    rows = tables["fig7"]
    learned = next((r for r in rows if r["kind"] == "learned"), None)
    fixed = [r for r in rows if r["kind"] == "fixed"]
    return learned, fixed


def best_cell(tables: Tables) -> Row | None:
    """The landscape's cheapest point among those that walked all N steps."""
    walked = [r for r in tables["landscape"] if stable(r)]
    return min(walked, key=lambda r: float(r["cost"])) if walked else None


def ridge_z_com_m(tables: Tables) -> float | None:
    """The mean CoM height of the landscape's stable episodes (m), for the ridge k/Z + t."""
    z = [num(r, "z_com_m") for r in tables["landscape"] if stable(r)]
    z = [v for v in z if v is not None]
    return float(np.mean(z)) if z else None
