"""The paper's claims and their verdicts, decided from the tables as written (``read_tables``)
by a pure function, ``verdicts``: anyone can recompute them from the CSV files. The rules are
documented constants and comparisons, not fitted to the paper's numbers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exogait.server.reproduce.settings import (
    PAPER_FIG7_GAIN_N,
    PAPER_LOAD_END_N,
    PAPER_LOAD_START_N,
    PAPER_MAX_UPDATES,
    PAPER_STEP_M,
    PAPER_TABLE3,
    SLOPES_DEG,
)
from exogait.server.reproduce.tables import Row, Tables, fig7_parts, fmt, integer, num, stable

STEP_TOLERANCE_M = 0.02
"""Claim 4 holds when the learned steps are within this distance of the paper's 0.147 m."""


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper, our number beside it, and whether it holds in our model."""

    claim: str
    statement: str
    paper: str
    ours: str
    verdict: str
    reason: str


def verdicts(tables: Tables) -> list[Verdict]:
    """Each claim of the paper, decided from the tables (``read_tables``); a pure function."""
    return [
        _claim_convergence(tables),
        _claim_load_falls(tables),
        _claim_learned_beats_fixed(tables),
        _claim_015_unstable(tables),
        _claim_load_rises_with_slope(tables),
        _claim_step_length(tables),
    ]


def _claim_convergence(tables: Tables) -> Verdict:
    rows = tables["table2"]
    parts, bad = [], []
    for r in rows:
        ok = stable(r, "learned_stable_steps")
        ok = ok and integer(r, "updates_to_converge") <= PAPER_MAX_UPDATES
        parts.append(
            f"case {r['case']}: {r['learned_stable_steps']}/{r['n_steps']}, "
            + (
                f"converged at update {r['updates_to_converge']}"
                if stable(r, "learned_stable_steps")
                else f"not converged at update {r['updates_run']}"
            )
        )
        if not ok:
            bad.append(r)
    reason = "every start ends stable N of N within 20 updates"
    if bad:
        reason = "; ".join(
            f"case {r['case']} ends {r['learned_stable_steps']}/{r['n_steps']} "
            f"({r['stop_reason']} after {r['updates_run']} of at most {r['max_updates']} updates)"
            for r in bad
        )
        if any(integer(r, "max_updates") < PAPER_MAX_UPDATES for r in bad):
            reason += "; this run allowed fewer updates than the paper's 20"
    return Verdict(
        "1",
        "Learning converges from every Table 2 start (learned gait stable N of N, <= 20 updates)",
        "all four converge within 20 updates, to [1.53, 0.13]",
        "; ".join(parts),
        "differs" if bad or not rows else "holds",
        reason if rows else "no Table 2 rows",
    )


def _claim_load_falls(tables: Tables) -> Verdict:
    rows = tables["table2"]
    walking = [r for r in rows if stable(r, "first_stable_steps")]
    parts = []
    for r in rows:
        first = fmt(num(r, "first_crutch_load_n"), 0, " N")
        final = fmt(num(r, "learned_crutch_load_n"), 0, " N")
        parts.append(
            f"case {r['case']}: {first} ({r['first_stable_steps']}/{r['n_steps']}) -> {final}"
        )
    rising = [
        r
        for r in walking
        if num(r, "learned_crutch_load_n") is None
        or num(r, "learned_crutch_load_n") >= num(r, "first_crutch_load_n")
    ]
    if not walking:
        verdict, reason = "differs", "no start walks N of N at first, so no load can fall"
    elif rising:
        verdict = "differs"
        reason = "load does not fall for case " + ", ".join(r["case"] for r in rising)
    else:
        drops = [num(r, "first_crutch_load_n") - num(r, "learned_crutch_load_n") for r in walking]
        span = f"{min(drops):.0f}" if len(drops) == 1 else f"{min(drops):.0f}-{max(drops):.0f}"
        verdict = "holds"
        reason = (
            f"load falls for every start that walks at first (by {span} N, against the "
            f"paper's {PAPER_LOAD_START_N - PAPER_LOAD_END_N:.0f} N)"
        )
    skipped = [r["case"] for r in rows if r not in walking]
    if skipped:
        reason += (
            f"; not compared: case {', '.join(skipped)}, whose first gait did not walk N of N"
            " (no stable gait's load to start from)"
        )
    return Verdict(
        "1b",
        "Learning lowers the crutch load of stable walking (first evaluation -> learned gait)",
        f"{PAPER_LOAD_START_N:.0f} N -> {PAPER_LOAD_END_N:.0f} N",
        "; ".join(parts),
        verdict,
        reason,
    )


def _claim_learned_beats_fixed(tables: Tables) -> Verdict:
    learned, fixed = fig7_parts(tables)
    statement = (
        "The learned gait is stable and loads the crutches less than every stable fixed step"
    )
    paper = "learned stable N of N, about 250 N below the 0.11 m fixed step"
    if learned is None:
        return Verdict("2", statement, paper, "-", "differs", "no learned gait in Fig. 7")
    load = num(learned, "crutch_load_n")
    stable_fixed = [r for r in fixed if stable(r)]
    ours = f"learned {learned['stable_steps']}/{learned['n_steps']}, {fmt(load, 0, ' N')}"
    by_g = {round(num(r, "fixed_step_m"), 3): r for r in fixed}
    if 0.11 in by_g and load is not None and num(by_g[0.11], "crutch_load_n") is not None:
        gain = num(by_g[0.11], "crutch_load_n") - load
        ours += f" ({abs(gain):.0f} N {'below' if gain >= 0 else 'above'} the 0.11 m step's)"
    if stable_fixed:
        best = min(stable_fixed, key=lambda r: num(r, "crutch_load_n"))
        ours += (
            f"; lowest stable fixed step {num(best, 'fixed_step_m'):.2f} m at "
            f"{fmt(num(best, 'crutch_load_n'), 0, ' N')}"
        )
    if not stable(learned):
        return Verdict(
            "2",
            statement,
            paper,
            ours,
            "differs",
            f"the learned gait is not stable: {learned['stable_steps']}/{learned['n_steps']}",
        )
    worse = [r for r in stable_fixed if load >= num(r, "crutch_load_n")]
    if worse:
        reason = (
            "stable fixed steps with a crutch load at or below the learned gait's: "
            + ", ".join(
                f"{num(r, 'fixed_step_m'):.2f} m ({fmt(num(r, 'crutch_load_n'), 0, ' N')})"
                for r in worse
            )
        )
        return Verdict("2", statement, paper, ours, "differs", reason + _fixed_spread(stable_fixed))
    if not stable_fixed:
        reason = "the learned gait is stable and no fixed step is"
    else:
        margin = min(num(r, "crutch_load_n") for r in stable_fixed) - load
        reason = (
            f"learned is stable and {margin:.0f} N below the best stable fixed step "
            f"(the paper's gain over 0.11 m was about {PAPER_FIG7_GAIN_N:.0f} N)"
            + _fixed_spread(stable_fixed)
        )
    return Verdict("2", statement, paper, ours, "holds", reason)


def _fixed_spread(stable_fixed: list[Row]) -> str:
    loads = [num(r, "crutch_load_n") for r in stable_fixed]
    steps = [num(r, "fixed_step_m") for r in stable_fixed]
    return (
        f"; the stable fixed steps of {min(steps):.2f}-{max(steps):.2f} m load the crutches "
        f"{min(loads):.0f}-{max(loads):.0f} N, so in our model the step length changes the "
        "crutch load by little and no gait can be far below them"
    )


def _claim_015_unstable(tables: Tables) -> Verdict:
    _, fixed = fig7_parts(tables)
    statement = "The 0.15 m fixed step is not stable on 12 degrees"
    paper = "0.15 m fixed step not stable (crutch load about the learned gait's)"
    row = next((r for r in fixed if round(num(r, "fixed_step_m"), 3) == 0.15), None)
    if row is None:
        return Verdict("2b", statement, paper, "-", "differs", "no 0.15 m fixed step in Fig. 7")
    ours = (
        f"0.15 m: {row['stable_steps']}/{row['n_steps']}, {fmt(num(row, 'crutch_load_n'), 0, ' N')}"
    )
    if stable(row):
        steps = sorted(num(r, "fixed_step_m") for r in fixed if stable(r))
        reason = (
            "the 0.15 m fixed step walks every step in our model (stable fixed steps: "
            + ", ".join(f"{g:.2f}" for g in steps)
            + " m)"
        )
        return Verdict("2b", statement, paper, ours, "differs", reason)
    return Verdict(
        "2b",
        statement,
        paper,
        ours,
        "holds",
        f"the 0.15 m fixed step fails ({row['fall'] or 'a step not completed'})",
    )


def _claim_load_rises_with_slope(tables: Tables) -> Verdict:
    rows = sorted(tables["table3"], key=lambda r: num(r, "slope_deg"))
    statement = "Crutch load rises with the slope (6 < 12 < 18 degrees)"
    paper = " / ".join(f"{PAPER_TABLE3[s][0]:.1f}" for s in SLOPES_DEG) + " N"
    loads = [num(r, "crutch_load_n") for r in rows]
    ours = "; ".join(
        f"{num(r, 'slope_deg'):g} deg: {fmt(x, 1, ' N')} ({r['stable_steps']}/{r['n_steps']})"
        for r, x in zip(rows, loads, strict=True)
    )
    if len(rows) < 2 or any(x is None for x in loads):
        missing = [
            f"{num(r, 'slope_deg'):g}" for r, x in zip(rows, loads, strict=True) if x is None
        ]
        reason = f"no stable step, so no load, on {', '.join(missing) or 'any'} deg"
        return Verdict("3", statement, paper, ours, "differs", reason)
    if all(a < b for a, b in zip(loads, loads[1:], strict=False)):
        return Verdict("3", statement, paper, ours, "holds", "load rises at each slope")
    if all(a > b for a, b in zip(loads, loads[1:], strict=False)):
        trend = "falls with the slope"
    else:
        trend = "does not rise monotonically"
    reason = (
        f"our crutch load {trend}; in single support the crutches hold the moment of the "
        "CoM's lean ahead of the stance ankle, and uphill the exoskeleton cannot shift the CoM "
        "as far ahead before the swing (the lower rear leg reaches its length limit), so the "
        "lean and the crutch load shrink with the slope (README; per-step lean_m)"
    )
    return Verdict("3", statement, paper, ours, "differs", reason)


def _claim_step_length(tables: Tables) -> Verdict:
    rows = tables["table2"]
    statement = f"The learned optimum is a step of about {PAPER_STEP_M} m"
    paper = f"[1.53, 0.13]: g = {PAPER_STEP_M} m at Z_com of about 90 cm"
    walked = [r for r in rows if stable(r, "learned_stable_steps")]
    ours = "; ".join(
        f"case {r['case']}: {fmt(num(r, 'learned_g_m'), 3, ' m')}"
        + ("" if r in walked else " (not stable)")
        for r in rows
    )
    if not walked:
        return Verdict("4", statement, paper, ours, "differs", "no start ends stable N of N")
    steps = [num(r, "learned_g_m") for r in walked]
    off = [g for g in steps if abs(g - PAPER_STEP_M) > STEP_TOLERANCE_M]
    if not off:
        return Verdict(
            "4",
            statement,
            paper,
            ours,
            "holds",
            f"every stable learned step is within {STEP_TOLERANCE_M * 100:.0f} cm of "
            f"{PAPER_STEP_M} m",
        )
    mean = float(np.mean(steps))
    reason = (
        f"stable learned steps {min(steps):.3f}-{max(steps):.3f} m (mean {mean:.3f} m, "
        f"{abs(PAPER_STEP_M - mean) * 100:.1f} cm {'shorter' if mean < PAPER_STEP_M else 'longer'}"
        f" than the paper's); {len(off)} of {len(steps)} outside the "
        f"{STEP_TOLERANCE_M * 100:.0f} cm tolerance"
    )
    if mean < PAPER_STEP_M:
        reason += _short_step_reason(tables)
    return Verdict("4", statement, paper, ours, "differs", reason)


def _short_step_reason(tables: Tables) -> str:
    """Why the learning shortens the step, from the landscape: how cost follows step length."""
    pts = [
        r
        for r in tables["landscape"]
        if stable(r) and num(r, "step_length_m") is not None and num(r, "crutch_load_n")
    ]
    if len(pts) < 3:
        return ""
    g = np.array([num(r, "step_length_m") for r in pts])
    c = np.array([float(r["cost"]) for r in pts])
    if np.ptp(g) == 0 or np.ptp(c) == 0:
        return ""
    r_gc = float(np.corrcoef(g, c)[0, 1])
    if r_gc <= 0:
        return ""
    short = pts[int(np.argmin(g))]
    near = pts[int(np.argmin(np.abs(g - PAPER_STEP_M)))]

    def point(r: Row) -> str:
        return (
            f"{num(r, 'step_length_m'):.3f} m: cost {float(r['cost']):.4f}, "
            f"{num(r, 'crutch_load_n'):.0f} N, {num(r, 'pitch_variance_deg2'):.2f} deg^2"
        )

    return (
        f"; in our HEHA the cost rises with the step (landscape, {len(pts)} stable points with "
        f"steps {g.min():.3f}-{g.max():.3f} m: correlation of cost with step {r_gc:.2f}; "
        f"{point(short)} against {point(near)}), so PI^2 shortens the step towards the "
        "shortest that stays stable"
    )
