"""report.md: the stamp, the verdicts, then every table with the paper's numbers beside ours,
all read from the tables as written (``read_tables``); and reading a report's verdict rows
back (``parse_verdict_rows``)."""

from __future__ import annotations

from collections.abc import Sequence

from exogait.models.gait import Z_COM_UNIT_PER_M
from exogait.models.patient import Patient
from exogait.server.reproduce.claims import Verdict
from exogait.server.reproduce.convergence import CONVERGE_BAND
from exogait.server.reproduce.plots import PNG_FILES
from exogait.server.reproduce.settings import (
    PAPER_LOAD_END_N,
    PAPER_LOAD_START_N,
    PAPER_STEP_M,
    PAPER_TABLE3,
    TABLE2_STARTS,
    Settings,
)
from exogait.server.reproduce.tables import (
    CSV_FILES,
    Tables,
    best_cell,
    case_label,
    cases,
    fig7_parts,
    fmt,
    learned_row,
    num,
    ridge_z_com_m,
    stable,
    theta_text,
)

REPORT_FILE = "report.md"


def _esc(text: str) -> str:
    """A markdown table cell: a pipe in the text must not split it."""
    return text.replace("|", "\\|")


def verdict_cells(v: Verdict) -> list[str]:
    """The cells of a verdict's row in report.md, as the report writes them."""
    return [v.claim, _esc(v.statement), _esc(v.paper), _esc(v.ours), f"**{v.verdict}**",
            _esc(v.reason)]  # fmt: skip


def parse_verdict_rows(report_text: str) -> list[list[str]]:
    """The verdict rows of a report.md, split into cells (inverse of ``verdict_cells``)."""
    lines = report_text.splitlines()
    start = lines.index("## Verdicts")
    out = []
    for line in lines[start + 1 :]:
        if line.startswith("## "):
            break
        if line.startswith("| ") and not line.startswith("| claim") and "---" not in line:
            cells = [c.strip() for c in _split_row(line)]
            out.append(cells)
    return out


def _split_row(line: str) -> list[str]:
    """A markdown table row's cells, split on the pipes that ``_esc`` did not escape."""
    cells, cur, i = [], "", 1
    body = line.strip()
    while i < len(body) - 1:
        ch = body[i]
        if ch == "\\" and body[i + 1] == "|":
            cur += "\\|"
            i += 2
            continue
        if ch == "|":
            cells.append(cur)
            cur = ""
        else:
            cur += ch
        i += 1
    cells.append(cur)
    return cells


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A markdown table's lines."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    return out


def render_report(
    tables: Tables,
    found: list[Verdict],
    stamp: dict[str, str],
    settings: Settings,
    patient: Patient,
    image_prefix: str = "",
) -> str:
    """report.md: stamp, verdicts, then every table with the paper's numbers beside ours."""
    lines = ["# Reproduction of Huang et al. 2020 in exogait's HEHA", ""]
    lines += [f"- **{key}**: {value}" for key, value in stamp.items()]
    lines += [
        f"- **patient**: {patient.mass_kg:g} kg, {patient.height_m:g} m (default `Patient()`), "
        "exoskeleton 23.2 kg; crutch loads are in N",
        f"- **settings**: learning N = {settings.learn_steps} steps, K = 5 rollouts, at most "
        f"{settings.n_updates} updates, normalised cost with w = 1/3 each, seed 0; comparisons "
        f"{settings.compare_steps} steps; landscape {len(settings.grid_k)} x "
        f"{len(settings.grid_t)} grid of {settings.grid_steps}-step episodes",
        "",
        "Every number below is read from the CSV files beside this report; the verdicts are "
        "computed from them by `exogait.server.reproduce.verdicts(read_tables(dir))`. Nothing "
        "was tuned to the paper's numbers.",
        "",
        "## Verdicts",
        "",
    ]
    header = ["claim", "statement", "paper", "ours", "verdict", "reason"]
    lines += _table(header, [verdict_cells(v) for v in found])
    lines += ["", "## Table 2 / Fig. 6: convergence from the four starts (12 deg)", ""]
    rows = []
    for r in tables["table2"]:
        first = fmt(num(r, "first_crutch_load_n"), 0, " N")
        final = fmt(num(r, "learned_crutch_load_n"), 0, " N")
        rows.append(
            [
                f"{r['case']}: {theta_text(num(r, 'k0'), num(r, 't0'))}",
                f"{r['first_stable_steps']}/{r['n_steps']}",
                theta_text(num(r, "learned_k"), num(r, "learned_t")),
                "[1.53, 0.13]",
                fmt(num(r, "learned_g_m"), 3),
                f"{PAPER_STEP_M}",
                f"{r['learned_stable_steps']}/{r['n_steps']}",
                fmt(num(r, "learned_cost"), 4),
                f"{r['updates_to_converge']} ({r['stop_reason']} at {r['updates_run']})",
                "<= 20",
                f"{first} -> {final}",
                f"{PAPER_LOAD_START_N:.0f} N -> {PAPER_LOAD_END_N:.0f} N",
            ]
        )
    lines += _table(
        ["start [k, t]", "start m", "learned [k, t]", "paper", "learned g (m)", "paper",
         "learned m", "learned cost", "updates to converge (stop)", "paper",
         "crutch load first -> learned", "paper"],
        rows,
    )  # fmt: skip
    lines += [
        "",
        "Learned: the job's result, its best evaluated gait (the update whose noise-free "
        "evaluation cost least). "
        f"Updates to converge: the first update whose evaluation episode is stable for all N "
        f"steps with a cost within {CONVERGE_BAND:.0%} of the learned gait's (the stop index "
        "if no evaluation is stable). The paper gives one pair of crutch loads for "
        "the learning (660 N -> 360 N), not one per start. Per update: "
        f"`{CSV_FILES['fig6']}`.",
        "",
        f"![Fig. 6]({image_prefix}{PNG_FILES['fig6']})",
        "",
        "## Fig. 7: the learned gait against fixed steps (12 deg)",
        "",
    ]
    learned, fixed = fig7_parts(tables)
    by_g = {round(num(r, "fixed_step_m"), 3): r for r in fixed}
    learned_load = num(learned, "crutch_load_n") if learned else None
    rows = []
    for r in tables["fig7"]:
        load = num(r, "crutch_load_n")
        diff = "-"
        if load is not None and learned_load is not None and r is not learned:
            diff = f"{load - learned_load:+.0f} N"
        paper = "(figure not in the text)"
        if r["kind"] == "learned":
            paper = "stable N of N; about 250 N below 0.11 m"
        elif r["kind"] == "paper theta":
            paper = "the paper's learned optimum"
        elif r is by_g.get(0.11):
            paper = "about 250 N above the learned gait"
        elif r is by_g.get(0.15):
            paper = "about the learned gait's load; not stable"
        g = num(r, "fixed_step_m")
        rows.append(
            [
                _esc(r["label"]),
                theta_text(num(r, "k"), num(r, "t")) if g is None else f"g = {g:.2f} m",
                f"{r['stable_steps']}/{r['n_steps']}",
                fmt(load, 1),
                diff,
                fmt(num(r, "step_length_m"), 3),
                fmt(num(r, "pitch_variance_deg2"), 2),
                r["fall"] or "-",
                paper,
            ]
        )
    lines += _table(
        ["gait", "parameters", "stable m", "crutch load (N)", "vs learned", "mean step (m)",
         "pitch var (deg^2)", "stopped by", "paper"],
        rows,
    )  # fmt: skip
    lines += [
        "",
        "Crutch load is the mean over the stable steps. The last row walks the paper's learned "
        "parameters in our model, for reference; it is not part of any verdict.",
        "",
        f"![Fig. 7]({image_prefix}{PNG_FILES['fig7']})",
        "",
        "## Table 3: slopes of 6, 12 and 18 degrees",
        "",
    ]
    rows = []
    for r in sorted(tables["table3"], key=lambda r: num(r, "slope_deg")):
        slope = num(r, "slope_deg")
        p_load, p_m = PAPER_TABLE3.get(slope, (None, None))
        rows.append(
            [
                f"{slope:g} deg",
                theta_text(num(r, "learned_k"), num(r, "learned_t"))
                + f" ({r['learn_stop_reason']} at {r['learn_updates']})",
                fmt(num(r, "step_length_m"), 3),
                fmt(num(r, "crutch_load_n"), 1),
                fmt(p_load, 1),
                f"{r['stable_steps']}/{r['n_steps']}",
                f"{p_m}/10" if p_m is not None else "-",
                f"{r['paper_theta_stable_steps']}/{r['n_steps']}, "
                f"{fmt(num(r, 'paper_theta_crutch_load_n'), 1, ' N')}",
            ]
        )
    lines += _table(
        ["slope", "learned [k, t] (stop at update)", "mean step (m)", "crutch load (N)", "paper",
         "stable m", "paper", "paper's [1.53, 0.13] here: m, load"],
        rows,
    )  # fmt: skip
    lines += [
        "",
        f"Each slope learns from case 1's start ({theta_text(*TABLE2_STARTS[0])}) with N = "
        f"{settings.learn_steps}; 12 degrees is case 1's Table 2 job itself (same spec, same "
        "history). Then one episode with the learned [k, t].",
        "",
        "## The cost landscape (12 deg)",
        "",
    ]
    lines += _landscape_summary(tables)
    lines += [
        "",
        f"![cost landscape]({image_prefix}{PNG_FILES['landscape']})",
        "",
        "## Files",
        "",
    ]
    lines += [f"- `{f}`" for f in CSV_FILES.values()]
    lines += [f"- `{f}`" for f in PNG_FILES.values()]
    return "\n".join(lines) + "\n"


def _landscape_summary(tables: Tables) -> list[str]:
    """The landscape section's text: the grid, its best point, the ridge, the learned gaits."""
    rows = tables["landscape"]
    walked = [r for r in rows if stable(r)]
    best = best_cell(tables)
    z = ridge_z_com_m(tables)
    ks = sorted({float(r["k"]) for r in rows})
    ts = sorted({float(r["t"]) for r in rows})
    out = [
        f"Grid: k {ks[0]:g}..{ks[-1]:g} ({len(ks)} values), t {ts[0]:g}..{ts[-1]:g} "
        f"({len(ts)} values), {len(rows)} episodes; walked all N steps: {len(walked)}, "
        f"fell: {len(rows) - len(walked)} (cost > 1, drawn in greys on their own scale).",
        "",
    ]
    if best is None or z is None:
        return out + ["No grid point walked all N steps."]
    g_best = num(best, "step_length_m")
    costs = [float(r["cost"]) for r in walked]
    steps = [num(r, "step_length_m") for r in walked]
    ridge = [r for r in walked if abs(num(r, "step_length_m") - g_best) <= 0.01]
    ridge_k = [float(r["k"]) for r in ridge]
    ridge_c = [float(r["cost"]) for r in ridge]
    table = [
        ["best grid point", f"{theta_text(num(best, 'k'), num(best, 't'))}: cost "
         f"{float(best['cost']):.4f}, step {g_best:.3f} m, crutch "
         f"{fmt(num(best, 'crutch_load_n'), 0, ' N')}"],
        ["stable points", f"steps {min(steps):.3f}-{max(steps):.3f} m, cost "
         f"{min(costs):.4f}-{max(costs):.4f}"],
        ["mean Z_com (stable points)", f"{z * Z_COM_UNIT_PER_M:.1f} cm: the ridge k/Z + t = g "
         f"has slope dt/dk = -1/Z = {-1 / (z * Z_COM_UNIT_PER_M):.4f}"],
        ["along the ridge (step within 1 cm of the best)", f"{len(ridge)} points, k "
         f"{min(ridge_k):g}-{max(ridge_k):g}, cost {min(ridge_c):.4f}-{max(ridge_c):.4f}"],
        ["paper's [1.53, 0.13]", "not a grid point; its 10-step episode is in Fig. 7"],
    ]  # fmt: skip
    paths = []
    for case in cases(tables).values():
        learned = learned_row(tables, case)
        paths.append(
            f"{case_label(case)} -> "
            f"{theta_text(num(learned, 'learned_k'), num(learned, 'learned_t'))} "
            f"(step {fmt(num(learned, 'learned_g_m'), 3, ' m')})"
        )
    table.append(["learned gaits (stars)", "; ".join(paths)])
    out += _table(["", "ours (the paper has no landscape)"], table)
    out += [
        "",
        "Cost depends on [k, t] almost only through the step g = k / Z_com + t: for a nearly "
        "constant Z_com the iso-cost lines are the lines of constant k/Z + t (drawn), so k and t "
        "are not separately identified and PI^2 ends wherever on the ridge its noise took it.",
    ]
    return out
