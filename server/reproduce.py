"""``exogait reproduce``: the paper's tables and figures in our model, with computed verdicts.

Runs, for the default 75 kg / 1.75 m patient, Huang et al. 2020's experiments in our MuJoCo HEHA:

- **Table 2 / Fig. 6**: PI^2 from the four initial cases on 12 degrees (N = 6, K = 5, at most
  20 updates); the evaluation episode of every update.
- **Fig. 7**: the gait learned from case 1 against fixed steps of 0.10 ... 0.15 m, 10 steps.
- **Table 3**: learned per slope (6, 12, 18 degrees, from case 1's start), then 10 steps.
- **The cost landscape** over a (k, t) grid on 12 degrees, with the four learning paths.

Everything is written to one directory: a CSV per table, a PNG per figure and ``report.md``,
which sets the paper's numbers beside ours and gives a verdict per claim. The verdicts are
computed by ``verdicts(tables)`` from the CSV files as written (``read_tables``), so anyone
can recompute them from the files; nothing here is tuned to the paper's numbers.

Layering: this module only orchestrates (``models`` for the science, ``runner.EpisodePool``
and ``runner.LearningJob`` for the episodes); the CLI command is a thin wrapper around
``reproduce``.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

import exogait.models as models_package
from exogait.models.episode import EpisodeResult, EpisodeSpec
from exogait.models.gait import Z_COM_UNIT_PER_M
from exogait.models.landscape import K_RANGE, T_RANGE_M, cell_edges, grid_axis
from exogait.models.learning import Learner, LearnSpec
from exogait.models.patient import Patient
from exogait.server.outputs import check_file
from exogait.sessions.runner import EpisodePool, LearningJob, UpdateEvent
from exogait.sessions.stamp import VERSION, science_stamp

# --- the experiments -------------------------------------------------------------------------

TABLE2_STARTS: tuple[tuple[float, float], ...] = ((2.0, 0.1), (1.74, 0.0), (1.23, -0.2), (1.0, 0.3))
"""The paper's Table 2 initial cases [k, t]."""
LEARN_SLOPE_DEG = 12.0
FIXED_STEPS_M: tuple[float, ...] = (0.10, 0.11, 0.12, 0.13, 0.14, 0.15)
"""Fig. 7's fixed step lengths."""
SLOPES_DEG: tuple[float, ...] = (6.0, 12.0, 18.0)
"""Table 3's slopes."""

# --- the paper's numbers (Sect. 3.2) ---------------------------------------------------------

PAPER_THETA = (1.53, 0.13)
PAPER_STEP_M = 0.147
"""The step of [1.53, 0.13] at Z_com of about 90 cm (README, "Units of Z_com")."""
PAPER_MAX_UPDATES = 20
PAPER_LOAD_START_N = 660.0
PAPER_LOAD_END_N = 360.0
PAPER_FIG7_GAIN_N = 250.0
"""Fig. 7: the learned gait's crutch load is about 250 N below the 0.11 m fixed step's."""
PAPER_TABLE3 = {6.0: (283.4, 10), 12.0: (325.2, 10), 18.0: (408.7, 9)}
"""Table 3: slope -> (average crutch load N, stable steps of 10)."""

# --- how the verdicts are decided (documented constants, not fitted to anything) -------------

CONVERGE_BAND = 0.05
"""Updates to converge: the first update whose evaluation is stable for all N steps with a
cost within this fraction of the lowest cost of an evaluation that walks all N steps (with
w1 > 0, as here, the learned gait's)."""
STEP_TOLERANCE_M = 0.02
"""Claim 4 holds when the learned steps are within this distance of the paper's 0.147 m."""

CSV_FILES = {
    "table2": "table2_convergence.csv",
    "fig6": "fig6_history.csv",
    "fig7": "fig7_fixed_vs_learned.csv",
    "table3": "table3_slopes.csv",
    "landscape": "landscape.csv",
}
PNG_FILES = {
    "fig6": "fig6_learning.png",
    "fig7": "fig7_fixed_vs_learned.png",
    "landscape": "landscape.png",
}
REPORT_FILE = "report.md"

Tables = dict[str, list[dict[str, str]]]
"""Every CSV as read back: table name (a key of ``CSV_FILES``) -> rows as strings."""


@dataclass(frozen=True)
class Settings:
    """The size of a reproduction run."""

    n_updates: int
    learn_steps: int
    compare_steps: int
    grid_k: tuple[float, ...]
    grid_t: tuple[float, ...]
    grid_steps: int = 6


FULL = Settings(
    n_updates=20,
    learn_steps=6,
    compare_steps=10,
    grid_k=grid_axis(K_RANGE, 17),
    grid_t=grid_axis(T_RANGE_M, 25),
)
"""The paper's setting: N = 6 and 20 updates for learning, 10-step comparisons, a 17 x 25
grid (k every 0.1, t every 0.025)."""
QUICK = Settings(
    n_updates=4,
    learn_steps=4,
    compare_steps=6,
    grid_k=grid_axis(K_RANGE, 5),
    grid_t=grid_axis(T_RANGE_M, 5),
)
"""Every table, smaller: 4 updates of 4-step episodes, 6-step comparisons, a 5 x 5 grid."""


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper, our number beside it, and whether it holds in our model."""

    claim: str
    statement: str
    paper: str
    ours: str
    verdict: str
    reason: str


@dataclass(frozen=True)
class Report:
    """What ``reproduce`` wrote."""

    out_dir: Path
    report_path: Path
    csv_paths: dict[str, Path]
    png_paths: dict[str, Path]
    verdicts: list[Verdict]
    elapsed_s: float
    command: str
    quick: bool
    settings: Settings = field(repr=False, default=FULL)


# --- number formatting shared by the CSVs and the report -------------------------------------


def _cell(x: object) -> str:
    """A CSV cell: floats in full precision, None (no value) as empty."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "1" if x else "0"
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else ""
    return str(x)


def _num(row: dict[str, str], key: str) -> float | None:
    text = row[key].strip()
    return float(text) if text else None


def _int(row: dict[str, str], key: str) -> int:
    return int(row[key])


def _fmt(x: float | None, digits: int = 1, unit: str = "") -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}{unit}"


def _theta(k: float | None, t: float | None) -> str:
    return f"[{_fmt(k, 3)}, {_fmt(t, 3)}]"


class _Outputs:
    """A run's files: written into a hidden directory in ``out_dir`` and moved into place
    together once all are written, so that a run that fails (a full disk) or is interrupted
    leaves the files of an earlier run as they were, never some of each."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        try:
            self.stage = Path(tempfile.mkdtemp(dir=out_dir, prefix=".reproduce-"))
        except OSError as exc:
            raise ValueError(f"out_dir {out_dir}: cannot write in it: {exc.strerror}") from None

    @contextmanager
    def writing(self, name: str) -> Iterator[Path]:
        """Where to write ``name``; an ``OSError`` meanwhile (a full disk, say) becomes the
        ``ValueError`` naming ``out_dir`` that ``reproduce`` documents (the CLI's ``--out``)."""
        try:
            yield self.stage / name
        except OSError as exc:
            raise ValueError(
                f"out_dir {self.out_dir}: cannot write {name}: {exc.strerror or exc}"
            ) from None

    def write_csv(
        self, name: str, columns: Sequence[str], rows: Sequence[Sequence[object]]
    ) -> None:
        with self.writing(name) as path, path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            writer.writerows([[_cell(x) for x in row] for row in rows])

    def commit(self) -> None:
        """Move every file written into ``out_dir``, each replacing its earlier version."""
        for path in sorted(self.stage.iterdir()):
            with self.writing(path.name):
                os.replace(path, self.out_dir / path.name)
        self.stage.rmdir()

    def discard(self) -> None:
        shutil.rmtree(self.stage, ignore_errors=True)


def read_tables(out_dir: Path) -> Tables:
    """Read back every CSV that ``reproduce`` wrote into ``out_dir``."""
    tables: Tables = {}
    for name, filename in CSV_FILES.items():
        with (Path(out_dir) / filename).open(newline="") as f:
            tables[name] = list(csv.DictReader(f))
    return tables


# --- the convergence rule ---------------------------------------------------------------------


def updates_to_converge(costs: Sequence[float], stable_steps: Sequence[int], n_steps: int) -> int:
    """The first update whose evaluation walks all ``n_steps`` with a cost within
    ``CONVERGE_BAND`` of the lowest cost among the evaluations that do (with w1 > 0 a fall
    costs more than any walk, so that is the learned gait, ``Learner.result``); the last
    (stop) index if no evaluation walks all ``n_steps``.

    Measured against the learned gait, not the last evaluation: the result is the best
    evaluated gait, and a later update that strays (PI^2's mean can land just past the
    shortest stable step) does not undo having reached it.
    """
    if not costs or len(costs) != len(stable_steps):
        raise ValueError("costs and stable_steps must be equally long and not empty")
    walked = [c for c, m in zip(costs, stable_steps, strict=True) if m == n_steps]
    if not walked:
        return len(costs) - 1
    best = min(walked)
    return next(
        i
        for i, (c, m) in enumerate(zip(costs, stable_steps, strict=True))
        if m == n_steps and c <= best + CONVERGE_BAND * abs(best)
    )


# --- running the experiments -----------------------------------------------------------------


def _learn_spec(k0: float, t0: float, slope_deg: float, settings: Settings, patient: Patient):
    return LearnSpec(
        k0=k0,
        t0=t0,
        slope_deg=slope_deg,
        n_steps=settings.learn_steps,
        n_updates=settings.n_updates,
        patient=patient,
    )


def _episode(
    patient: Patient,
    slope_deg: float,
    n_steps: int,
    k: float = PAPER_THETA[0],
    t: float = PAPER_THETA[1],
    fixed_step_m: float | None = None,
) -> EpisodeSpec:
    return EpisodeSpec(
        k=float(k),
        t=float(t),
        slope_deg=slope_deg,
        n_steps=n_steps,
        fixed_step_m=fixed_step_m,
        patient=patient,
        record=False,
    )


def _number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _mean_step(result: EpisodeResult) -> float | None:
    return float(np.mean([s.g_m for s in result.steps])) if result.steps else None


def _mean_z(result: EpisodeResult) -> float | None:
    return float(np.mean([s.z_com_m for s in result.steps])) if result.steps else None


def _learn_all(
    specs: dict[str, LearnSpec], pool: EpisodePool, say: Callable[[str], None]
) -> dict[str, Learner]:
    """Run the learning jobs concurrently on the one pool (each job's history is a pure
    function of its spec, so running them together changes nothing but the wall time)."""
    jobs: dict[str, LearningJob] = {}
    for name, spec in specs.items():

        def on_update(event: UpdateEvent, name: str = name) -> None:
            load = _fmt(event.crutch_load_n, 0, " N")
            say(
                f"  {name}: update {event.index}/{event.n_updates} "
                f"[k, t] = {_theta(*event.theta)} cost {event.cost:.4f} "
                f"m {event.m}/{event.n_steps} crutch {load}"
                + (f" ({event.stop_reason})" if event.done else "")
            )

        jobs[name] = LearningJob(spec, pool, on_update=on_update)
    with ThreadPoolExecutor(max_workers=len(jobs)) as threads:
        futures = {name: threads.submit(job.run) for name, job in jobs.items()}
        try:
            return {name: future.result() for name, future in futures.items()}
        except BaseException:
            for job in jobs.values():
                job.cancel()
            raise


SOURCE_ROOT = Path(models_package.__file__).resolve().parents[1]
"""The checkout (or site-packages) holding the layer folders."""
SOURCE_FOLDERS = ("models", "sessions", "web", "server")


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=SOURCE_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def _commit() -> str:
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return "unknown (not a git checkout)"
    # The package's own files, untracked ones included: they are the code that ran.
    dirty = _git("status", "--porcelain", "--", *SOURCE_FOLDERS)
    return commit + (f" (with uncommitted changes in {', '.join(SOURCE_FOLDERS)})" if dirty else "")


def default_command(out_dir: Path, quick: bool, workers: int | None) -> str:
    """The ``exogait reproduce`` command line that makes this run."""
    parts = ["exogait", "reproduce", "--out", str(out_dir)]
    if quick:
        parts.append("--quick")
    if workers is not None:
        parts += ["--workers", str(workers)]
    return " ".join(parts)


def reproduce(
    out_dir: Path,
    quick: bool = False,
    workers: int | None = None,
    progress: Callable[[str], None] = lambda _m: None,
    command: str | None = None,
) -> Report:
    """Run every experiment, write the CSVs, PNGs and ``report.md`` into ``out_dir``.

    ``workers`` worker processes walk the episodes (default: all cores); ``progress`` gets a
    line per stage and per learning update; ``command`` is stamped on the report (default: the
    equivalent ``exogait reproduce`` command). Raises ``ValueError`` naming ``out_dir`` when it
    is not a usable directory or one of its outputs cannot be written (each is tried before any
    work), or naming ``workers``. The files replace those of an earlier run all at the end, so
    a run that fails or is interrupted leaves the earlier run's files as they were.
    """
    out_dir = Path(out_dir)
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"out_dir {out_dir} is a file, not a directory")
    if not out_dir.parent.is_dir():  # a mistyped path, not a tree to make
        raise ValueError(f"out_dir {out_dir} cannot be created: no directory {out_dir.parent}")
    try:
        out_dir.mkdir(exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out_dir {out_dir} cannot be created: {exc.strerror or exc}") from None
    outputs = _Outputs(out_dir)
    try:
        for name in (*CSV_FILES.values(), *PNG_FILES.values(), REPORT_FILE):
            with outputs.writing(name):
                check_file(out_dir / name)  # now, not after minutes of learning
        report = _run(out_dir, outputs, quick, workers, command, progress)
    except BaseException:
        outputs.discard()
        raise
    outputs.commit()
    return report


def _run(
    out_dir: Path,
    outputs: _Outputs,
    quick: bool,
    workers: int | None,
    command: str | None,
    progress: Callable[[str], None],
) -> Report:
    """``reproduce``'s experiments and files, written into ``outputs``."""
    settings = QUICK if quick else FULL
    command = command or default_command(out_dir, quick, workers)
    patient = Patient()
    lock = threading.Lock()

    def say(message: str) -> None:
        with lock:
            progress(message)

    started = time.perf_counter()
    commit = _commit()  # the code as it was when the run started
    with EpisodePool(workers) as pool:
        n_workers = pool.workers
        say(
            f"reproduce ({'quick' if quick else 'full'}) into {out_dir} on {pool.workers} "
            f"worker(s): Table 2 / Fig. 6 (4 starts) and Table 3 learning (6, 18 deg) ..."
        )
        specs = {
            f"case {i + 1} [{k0:g}, {t0:g}]": _learn_spec(
                k0, t0, LEARN_SLOPE_DEG, settings, patient
            )
            for i, (k0, t0) in enumerate(TABLE2_STARTS)
        }
        case_names = list(specs)
        k0, t0 = TABLE2_STARTS[0]
        slope_specs: dict[float, str] = {}
        for slope in SLOPES_DEG:
            spec = _learn_spec(k0, t0, slope, settings, patient)
            same = [name for name in case_names if specs[name] == spec]
            if same:  # 12 degrees from case 1 is case 1's job: learned once, used twice
                slope_specs[slope] = same[0]
            else:
                name = f"table 3, {slope:g} deg"
                specs[name] = spec
                slope_specs[slope] = name
        learners = _learn_all(specs, pool, say)

        fig6_rows, table2_rows = [], []
        for i, name in enumerate(case_names):
            learner = learners[name]
            spec = specs[name]
            hist = learner.history
            for u in hist:
                ev = u.evaluation
                fig6_rows.append(
                    [i + 1, spec.k0, spec.t0, u.index, u.theta[0], u.theta[1], ev.cost, ev.m,
                     spec.n_steps, ev.crutch_load_n, ev.pitch_variance_deg2, ev.step_length_m,
                     ev.fall or ""]
                )  # fmt: skip
            first, best = hist[0].evaluation, learner.result
            converge = updates_to_converge(
                [u.evaluation.cost for u in hist], [u.evaluation.m for u in hist], spec.n_steps
            )
            table2_rows.append(
                [i + 1, spec.k0, spec.t0, spec.slope_deg, spec.n_steps, spec.n_updates, first.m,
                 first.crutch_load_n, best.theta[0], best.theta[1],
                 best.evaluation.step_length_m, best.evaluation.m, best.evaluation.cost,
                 best.evaluation.crutch_load_n, best.evaluation.pitch_variance_deg2,
                 hist[-1].index, converge, learner.stop_reason]
            )  # fmt: skip
        outputs.write_csv(CSV_FILES["fig6"], FIG6_COLUMNS, fig6_rows)
        outputs.write_csv(CSV_FILES["table2"], TABLE2_COLUMNS, table2_rows)

        n = settings.compare_steps
        learned = learners[case_names[0]].result.theta
        say(f"Fig. 7: learned {_theta(*learned)} (case 1) against fixed steps, {n} steps ...")
        fig7_specs = [("learned (case 1)", "learned", _episode(patient, 12.0, n, *learned))]
        fig7_specs += [
            (f"fixed {g:.2f} m", "fixed", _episode(patient, 12.0, n, fixed_step_m=g))
            for g in FIXED_STEPS_M
        ]
        fig7_specs.append(("paper's [1.53, 0.13]", "paper theta", _episode(patient, 12.0, n)))
        fig7_rows = []
        for (label, kind, spec), res in zip(
            fig7_specs, pool.walk([s for _, _, s in fig7_specs]), strict=True
        ):
            fixed_g = spec.fixed_step_m
            fig7_rows.append(
                [label, kind, None if fixed_g is not None else spec.k,
                 None if fixed_g is not None else spec.t, fixed_g, spec.slope_deg, n, res.m,
                 _number(res.mean_crutch_load_n), _number(res.mean_pitch_variance_deg2),
                 _mean_step(res), res.cost, res.fall or ""]
            )  # fmt: skip
        outputs.write_csv(CSV_FILES["fig7"], FIG7_COLUMNS, fig7_rows)

        say(f"Table 3: the learned gait of each slope and the paper's [1.53, 0.13], {n} steps ...")
        t3_specs = []
        for slope in SLOPES_DEG:
            theta = learners[slope_specs[slope]].result.theta
            t3_specs += [
                _episode(patient, slope, n, *theta),
                _episode(patient, slope, n),
            ]
        t3_results = pool.walk(t3_specs)
        t3_rows = []
        for j, slope in enumerate(SLOPES_DEG):
            learner = learners[slope_specs[slope]]
            res, ref = t3_results[2 * j], t3_results[2 * j + 1]
            theta = learner.result.theta
            t3_rows.append(
                [slope, learner.spec.k0, learner.spec.t0, learner.spec.n_steps,
                 learner.history[-1].index, learner.stop_reason, theta[0], theta[1], n, res.m,
                 _number(res.mean_crutch_load_n), _number(res.mean_pitch_variance_deg2),
                 _mean_step(res), res.cost, res.fall or "", ref.m, _number(ref.mean_crutch_load_n)]
            )  # fmt: skip
        outputs.write_csv(CSV_FILES["table3"], TABLE3_COLUMNS, t3_rows)

        grid = [(k, t) for t in settings.grid_t for k in settings.grid_k]
        say(
            f"cost landscape: {len(settings.grid_k)} x {len(settings.grid_t)} (k, t) grid, "
            f"{settings.grid_steps}-step episodes on {LEARN_SLOPE_DEG:g} deg ..."
        )
        grid_results = pool.walk(
            [_episode(patient, LEARN_SLOPE_DEG, settings.grid_steps, k, t) for k, t in grid]
        )
        land_rows = [
            [k, t, settings.grid_steps, res.m, res.cost, _number(res.mean_crutch_load_n),
             _number(res.mean_pitch_variance_deg2), _mean_step(res), _mean_z(res), res.fall or ""]
            for (k, t), res in zip(grid, grid_results, strict=True)
        ]  # fmt: skip
        outputs.write_csv(CSV_FILES["landscape"], LANDSCAPE_COLUMNS, land_rows)

    say("figures, verdicts and report.md ...")
    tables = read_tables(outputs.stage)
    png_paths = {}
    for name, plot in (("fig6", plot_fig6), ("fig7", plot_fig7), ("landscape", plot_landscape)):
        with outputs.writing(PNG_FILES[name]) as path:
            plot(tables, path)
        png_paths[name] = out_dir / PNG_FILES[name]
    found = verdicts(tables)
    elapsed = time.perf_counter() - started
    stamp = {
        "exogait version": VERSION,
        "software stamp": science_stamp(),
        "git commit": commit,
        "command": f"`{command}`",
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "mode": "quick (smaller: every table, fewer updates and grid points)" if quick else "full",
        "wall time": f"{elapsed:.0f} s on {n_workers} worker process(es)",
    }
    report_path = out_dir / REPORT_FILE
    with outputs.writing(REPORT_FILE) as path, path.open("w") as f:
        f.write(render_report(tables, found, stamp, settings, patient))
    say(f"wrote {report_path} ({elapsed:.0f} s)")
    return Report(
        out_dir=out_dir,
        report_path=report_path,
        csv_paths={name: out_dir / f for name, f in CSV_FILES.items()},
        png_paths=png_paths,
        verdicts=found,
        elapsed_s=elapsed,
        command=command,
        quick=quick,
        settings=settings,
    )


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


# --- verdicts: computed from the tables as written -------------------------------------------


def _stable(row: dict[str, str], m_key: str = "stable_steps", n_key: str = "n_steps") -> bool:
    return _int(row, m_key) == _int(row, n_key)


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
        ok = _stable(r, "learned_stable_steps")
        ok = ok and _int(r, "updates_to_converge") <= PAPER_MAX_UPDATES
        parts.append(
            f"case {r['case']}: {r['learned_stable_steps']}/{r['n_steps']}, "
            + (
                f"converged at update {r['updates_to_converge']}"
                if _stable(r, "learned_stable_steps")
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
        if any(_int(r, "max_updates") < PAPER_MAX_UPDATES for r in bad):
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
    walking = [r for r in rows if _stable(r, "first_stable_steps")]
    parts = []
    for r in rows:
        first = _fmt(_num(r, "first_crutch_load_n"), 0, " N")
        final = _fmt(_num(r, "learned_crutch_load_n"), 0, " N")
        parts.append(
            f"case {r['case']}: {first} ({r['first_stable_steps']}/{r['n_steps']}) -> {final}"
        )
    rising = [
        r
        for r in walking
        if _num(r, "learned_crutch_load_n") is None
        or _num(r, "learned_crutch_load_n") >= _num(r, "first_crutch_load_n")
    ]
    if not walking:
        verdict, reason = "differs", "no start walks N of N at first, so no load can fall"
    elif rising:
        verdict = "differs"
        reason = "load does not fall for case " + ", ".join(r["case"] for r in rising)
    else:
        drops = [_num(r, "first_crutch_load_n") - _num(r, "learned_crutch_load_n") for r in walking]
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


def _fig7(tables: Tables) -> tuple[dict[str, str] | None, list[dict[str, str]]]:
    rows = tables["fig7"]
    learned = next((r for r in rows if r["kind"] == "learned"), None)
    fixed = [r for r in rows if r["kind"] == "fixed"]
    return learned, fixed


def _claim_learned_beats_fixed(tables: Tables) -> Verdict:
    learned, fixed = _fig7(tables)
    statement = (
        "The learned gait is stable and loads the crutches less than every stable fixed step"
    )
    paper = "learned stable N of N, about 250 N below the 0.11 m fixed step"
    if learned is None:
        return Verdict("2", statement, paper, "-", "differs", "no learned gait in Fig. 7")
    load = _num(learned, "crutch_load_n")
    stable_fixed = [r for r in fixed if _stable(r)]
    ours = f"learned {learned['stable_steps']}/{learned['n_steps']}, {_fmt(load, 0, ' N')}"
    by_g = {round(_num(r, "fixed_step_m"), 3): r for r in fixed}
    if 0.11 in by_g and load is not None and _num(by_g[0.11], "crutch_load_n") is not None:
        gain = _num(by_g[0.11], "crutch_load_n") - load
        ours += f" ({abs(gain):.0f} N {'below' if gain >= 0 else 'above'} the 0.11 m step's)"
    if stable_fixed:
        best = min(stable_fixed, key=lambda r: _num(r, "crutch_load_n"))
        ours += (
            f"; lowest stable fixed step {_num(best, 'fixed_step_m'):.2f} m at "
            f"{_fmt(_num(best, 'crutch_load_n'), 0, ' N')}"
        )
    if not _stable(learned):
        return Verdict(
            "2",
            statement,
            paper,
            ours,
            "differs",
            f"the learned gait is not stable: {learned['stable_steps']}/{learned['n_steps']}",
        )
    worse = [r for r in stable_fixed if load >= _num(r, "crutch_load_n")]
    if worse:
        reason = (
            "stable fixed steps with a crutch load at or below the learned gait's: "
            + ", ".join(
                f"{_num(r, 'fixed_step_m'):.2f} m ({_fmt(_num(r, 'crutch_load_n'), 0, ' N')})"
                for r in worse
            )
        )
        return Verdict("2", statement, paper, ours, "differs", reason + _fixed_spread(stable_fixed))
    if not stable_fixed:
        reason = "the learned gait is stable and no fixed step is"
    else:
        margin = min(_num(r, "crutch_load_n") for r in stable_fixed) - load
        reason = (
            f"learned is stable and {margin:.0f} N below the best stable fixed step "
            f"(the paper's gain over 0.11 m was about {PAPER_FIG7_GAIN_N:.0f} N)"
            + _fixed_spread(stable_fixed)
        )
    return Verdict("2", statement, paper, ours, "holds", reason)


def _fixed_spread(stable_fixed: list[dict[str, str]]) -> str:
    loads = [_num(r, "crutch_load_n") for r in stable_fixed]
    steps = [_num(r, "fixed_step_m") for r in stable_fixed]
    return (
        f"; the stable fixed steps of {min(steps):.2f}-{max(steps):.2f} m load the crutches "
        f"{min(loads):.0f}-{max(loads):.0f} N, so in our model the step length changes the "
        "crutch load by little and no gait can be far below them"
    )


def _claim_015_unstable(tables: Tables) -> Verdict:
    _, fixed = _fig7(tables)
    statement = "The 0.15 m fixed step is not stable on 12 degrees"
    paper = "0.15 m fixed step not stable (crutch load about the learned gait's)"
    row = next((r for r in fixed if round(_num(r, "fixed_step_m"), 3) == 0.15), None)
    if row is None:
        return Verdict("2b", statement, paper, "-", "differs", "no 0.15 m fixed step in Fig. 7")
    ours = (
        f"0.15 m: {row['stable_steps']}/{row['n_steps']}, "
        f"{_fmt(_num(row, 'crutch_load_n'), 0, ' N')}"
    )
    if _stable(row):
        steps = sorted(_num(r, "fixed_step_m") for r in fixed if _stable(r))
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
    rows = sorted(tables["table3"], key=lambda r: _num(r, "slope_deg"))
    statement = "Crutch load rises with the slope (6 < 12 < 18 degrees)"
    paper = " / ".join(f"{PAPER_TABLE3[s][0]:.1f}" for s in SLOPES_DEG) + " N"
    loads = [_num(r, "crutch_load_n") for r in rows]
    ours = "; ".join(
        f"{_num(r, 'slope_deg'):g} deg: {_fmt(x, 1, ' N')} ({r['stable_steps']}/{r['n_steps']})"
        for r, x in zip(rows, loads, strict=True)
    )
    if len(rows) < 2 or any(x is None for x in loads):
        missing = [
            f"{_num(r, 'slope_deg'):g}" for r, x in zip(rows, loads, strict=True) if x is None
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
    stable = [r for r in rows if _stable(r, "learned_stable_steps")]
    ours = "; ".join(
        f"case {r['case']}: {_fmt(_num(r, 'learned_g_m'), 3, ' m')}"
        + ("" if r in stable else " (not stable)")
        for r in rows
    )
    if not stable:
        return Verdict("4", statement, paper, ours, "differs", "no start ends stable N of N")
    steps = [_num(r, "learned_g_m") for r in stable]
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


# --- figures ------------------------------------------------------------------------------------


def _short_step_reason(tables: Tables) -> str:
    """Why the learning shortens the step, from the landscape: how cost follows step length."""
    pts = [
        r
        for r in tables["landscape"]
        if _stable(r) and _num(r, "step_length_m") is not None and _num(r, "crutch_load_n")
    ]
    if len(pts) < 3:
        return ""
    g = np.array([_num(r, "step_length_m") for r in pts])
    c = np.array([float(r["cost"]) for r in pts])
    if np.ptp(g) == 0 or np.ptp(c) == 0:
        return ""
    r_gc = float(np.corrcoef(g, c)[0, 1])
    if r_gc <= 0:
        return ""
    short = pts[int(np.argmin(g))]
    near = pts[int(np.argmin(np.abs(g - PAPER_STEP_M)))]

    def point(r: dict[str, str]) -> str:
        return (
            f"{_num(r, 'step_length_m'):.3f} m: cost {float(r['cost']):.4f}, "
            f"{_num(r, 'crutch_load_n'):.0f} N, {_num(r, 'pitch_variance_deg2'):.2f} deg^2"
        )

    return (
        f"; in our HEHA the cost rises with the step (landscape, {len(pts)} stable points with "
        f"steps {g.min():.3f}-{g.max():.3f} m: correlation of cost with step {r_gc:.2f}; "
        f"{point(short)} against {point(near)}), so PI^2 shortens the step towards the "
        "shortest that stays stable"
    )


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cases(tables: Tables) -> dict[str, list[dict[str, str]]]:
    cases: dict[str, list[dict[str, str]]] = {}
    for r in tables["fig6"]:
        cases.setdefault(r["case"], []).append(r)
    return cases


def _learned(tables: Tables, case: list[dict[str, str]]) -> dict[str, str]:
    """The Table 2 row of a case (its Fig. 6 rows): the learned gait, ``Learner.result``."""
    return next(r for r in tables["table2"] if r["case"] == case[0]["case"])


def _case_label(rows: list[dict[str, str]]) -> str:
    r = rows[0]
    return f"case {r['case']} [{float(r['k0']):g}, {float(r['t0']):g}]"


def _nan(x: float | None) -> float:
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
        for rows in _cases(tables).values():
            x = [int(r["update"]) for r in rows]
            y = [_nan(_num(r, key)) for r in rows]
            ax.plot(x, y, marker="o", ms=3, label=_case_label(rows))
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
    loads = [_nan(_num(r, "crutch_load_n")) for r in rows]
    bars = a.bar(x, np.nan_to_num(loads), color=colours)
    for bar, r, load in zip(bars, rows, loads, strict=True):
        if not _stable(r):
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def ridge_z_com_m(tables: Tables) -> float | None:
    """The mean CoM height of the landscape's stable episodes (m), for the ridge k/Z + t."""
    z = [_num(r, "z_com_m") for r in tables["landscape"] if _stable(r)]
    z = [v for v in z if v is not None]
    return float(np.mean(z)) if z else None


def plot_landscape(tables: Tables, path: Path) -> Path:
    """Heatmap of the cost over the (k, t) grid: completed episodes on one colour scale,
    episodes that fell on another; the four learning paths and the ridge k/Z + t = g."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap, Normalize

    rows = tables["landscape"]
    ks = sorted({float(r["k"]) for r in rows})
    ts = sorted({float(r["t"]) for r in rows})
    cost = np.full((len(ts), len(ks)), np.nan)
    stable = np.zeros_like(cost, dtype=bool)
    for r in rows:
        i, j = ts.index(float(r["t"])), ks.index(float(r["k"]))
        cost[i, j] = float(r["cost"])
        stable[i, j] = _stable(r)

    fig, ax = plt.subplots(figsize=(9, 7.5))
    ke, te = cell_edges(ks), cell_edges(ts)
    ok = np.ma.masked_where(~stable, cost)
    fell = np.ma.masked_where(stable, cost)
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
        best = _best_cell(tables)
        ridges = [(PAPER_STEP_M, "paper's step 0.147 m", "m", "--")]
        if best is not None:
            ridges.insert(0, (_num(best, "step_length_m"), "best cell's step", "c", "-"))
        for g, label, colour, style in ridges:
            ax.plot(
                k_line, g - k_line / zc, color=colour, ls=style, lw=1.2,
                label=f"ridge k/Z + t = {g:.3f} m ({label}, Z = {zc:.0f} cm)",
            )  # fmt: skip
    for n, case in enumerate(_cases(tables).values()):
        k = [float(r["k"]) for r in case]
        t = [float(r["t"]) for r in case]
        all_k += k
        all_t += t
        colour = f"C{n}"
        ax.plot(k, t, "-o", color=colour, ms=3, lw=1.2, label=_case_label(case))
        ax.plot(k[0], t[0], "s", color=colour, ms=8, mec="k")
        learned = _learned(tables, case)
        ax.plot(
            _num(learned, "learned_k"), _num(learned, "learned_t"), "*", color=colour, ms=14,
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _best_cell(tables: Tables) -> dict[str, str] | None:
    stable = [r for r in tables["landscape"] if _stable(r)]
    return min(stable, key=lambda r: float(r["cost"])) if stable else None


# --- the report ---------------------------------------------------------------------------------


def _esc(text: str) -> str:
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
        first = _fmt(_num(r, "first_crutch_load_n"), 0, " N")
        final = _fmt(_num(r, "learned_crutch_load_n"), 0, " N")
        rows.append(
            [
                f"{r['case']}: {_theta(_num(r, 'k0'), _num(r, 't0'))}",
                f"{r['first_stable_steps']}/{r['n_steps']}",
                _theta(_num(r, "learned_k"), _num(r, "learned_t")),
                "[1.53, 0.13]",
                _fmt(_num(r, "learned_g_m"), 3),
                f"{PAPER_STEP_M}",
                f"{r['learned_stable_steps']}/{r['n_steps']}",
                _fmt(_num(r, "learned_cost"), 4),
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
    learned, fixed = _fig7(tables)
    by_g = {round(_num(r, "fixed_step_m"), 3): r for r in fixed}
    learned_load = _num(learned, "crutch_load_n") if learned else None
    rows = []
    for r in tables["fig7"]:
        load = _num(r, "crutch_load_n")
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
        g = _num(r, "fixed_step_m")
        rows.append(
            [
                _esc(r["label"]),
                _theta(_num(r, "k"), _num(r, "t")) if g is None else f"g = {g:.2f} m",
                f"{r['stable_steps']}/{r['n_steps']}",
                _fmt(load, 1),
                diff,
                _fmt(_num(r, "step_length_m"), 3),
                _fmt(_num(r, "pitch_variance_deg2"), 2),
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
    for r in sorted(tables["table3"], key=lambda r: _num(r, "slope_deg")):
        slope = _num(r, "slope_deg")
        p_load, p_m = PAPER_TABLE3.get(slope, (None, None))
        rows.append(
            [
                f"{slope:g} deg",
                _theta(_num(r, "learned_k"), _num(r, "learned_t"))
                + f" ({r['learn_stop_reason']} at {r['learn_updates']})",
                _fmt(_num(r, "step_length_m"), 3),
                _fmt(_num(r, "crutch_load_n"), 1),
                _fmt(p_load, 1),
                f"{r['stable_steps']}/{r['n_steps']}",
                f"{p_m}/10" if p_m is not None else "-",
                f"{r['paper_theta_stable_steps']}/{r['n_steps']}, "
                f"{_fmt(_num(r, 'paper_theta_crutch_load_n'), 1, ' N')}",
            ]
        )
    lines += _table(
        ["slope", "learned [k, t] (stop at update)", "mean step (m)", "crutch load (N)", "paper",
         "stable m", "paper", "paper's [1.53, 0.13] here: m, load"],
        rows,
    )  # fmt: skip
    lines += [
        "",
        f"Each slope learns from case 1's start ({_theta(*TABLE2_STARTS[0])}) with N = "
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
    rows = tables["landscape"]
    stable = [r for r in rows if _stable(r)]
    best = _best_cell(tables)
    z = ridge_z_com_m(tables)
    ks = sorted({float(r["k"]) for r in rows})
    ts = sorted({float(r["t"]) for r in rows})
    out = [
        f"Grid: k {ks[0]:g}..{ks[-1]:g} ({len(ks)} values), t {ts[0]:g}..{ts[-1]:g} "
        f"({len(ts)} values), {len(rows)} episodes; walked all N steps: {len(stable)}, "
        f"fell: {len(rows) - len(stable)} (cost > 1, drawn in greys on their own scale).",
        "",
    ]
    if best is None or z is None:
        return out + ["No grid point walked all N steps."]
    g_best = _num(best, "step_length_m")
    costs = [float(r["cost"]) for r in stable]
    steps = [_num(r, "step_length_m") for r in stable]
    ridge = [r for r in stable if abs(_num(r, "step_length_m") - g_best) <= 0.01]
    ridge_k = [float(r["k"]) for r in ridge]
    ridge_c = [float(r["cost"]) for r in ridge]
    table = [
        ["best grid point", f"{_theta(_num(best, 'k'), _num(best, 't'))}: cost "
         f"{float(best['cost']):.4f}, step {g_best:.3f} m, crutch "
         f"{_fmt(_num(best, 'crutch_load_n'), 0, ' N')}"],
        ["stable points", f"steps {min(steps):.3f}-{max(steps):.3f} m, cost "
         f"{min(costs):.4f}-{max(costs):.4f}"],
        ["mean Z_com (stable points)", f"{z * Z_COM_UNIT_PER_M:.1f} cm: the ridge k/Z + t = g "
         f"has slope dt/dk = -1/Z = {-1 / (z * Z_COM_UNIT_PER_M):.4f}"],
        ["along the ridge (step within 1 cm of the best)", f"{len(ridge)} points, k "
         f"{min(ridge_k):g}-{max(ridge_k):g}, cost {min(ridge_c):.4f}-{max(ridge_c):.4f}"],
        ["paper's [1.53, 0.13]", "not a grid point; its 10-step episode is in Fig. 7"],
    ]  # fmt: skip
    paths = []
    for case in _cases(tables).values():
        learned = _learned(tables, case)
        paths.append(
            f"{_case_label(case)} -> "
            f"{_theta(_num(learned, 'learned_k'), _num(learned, 'learned_t'))} "
            f"(step {_fmt(_num(learned, 'learned_g_m'), 3, ' m')})"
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
