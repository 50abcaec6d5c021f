"""``reproduce``: check the output directory, run every experiment on one ``EpisodePool``,
write the CSVs, then the figures, the verdicts and report.md from the CSVs as written, all
staged and moved into place together at the end."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from exogait.models.patient import Patient
from exogait.server.outputs import check_file
from exogait.server.reproduce import experiments, learning
from exogait.server.reproduce.claims import Verdict, verdicts
from exogait.server.reproduce.plots import PLOTS, PNG_FILES
from exogait.server.reproduce.provenance import source_commit, stamp
from exogait.server.reproduce.report import REPORT_FILE, render_report
from exogait.server.reproduce.settings import (
    FULL,
    LEARN_SLOPE_DEG,
    QUICK,
    SLOPES_DEG,
    Settings,
)
from exogait.server.reproduce.staging import StagedOutputs
from exogait.server.reproduce.tables import COLUMNS, CSV_FILES, read_tables, theta_text
from exogait.sessions.runner import EpisodePool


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
    outputs = StagedOutputs(out_dir)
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
    outputs: StagedOutputs,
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
        # The learning jobs report from their threads; one line at a time.
        with lock:
            progress(message)

    started = time.perf_counter()
    commit = source_commit()  # the code as it was when the run started
    with EpisodePool(workers) as pool:
        n_workers = pool.workers
        say(
            f"reproduce ({'quick' if quick else 'full'}) into {out_dir} on {pool.workers} "
            f"worker(s): Table 2 / Fig. 6 (4 starts) and Table 3 learning (6, 18 deg) ..."
        )
        plan = learning.plan(settings, patient)
        learners = learning.learn_all(plan.specs, pool, say)
        outputs.write_csv(CSV_FILES["fig6"], COLUMNS["fig6"], learning.fig6_rows(plan, learners))
        outputs.write_csv(
            CSV_FILES["table2"], COLUMNS["table2"], learning.table2_rows(plan, learners)
        )

        n = settings.compare_steps
        learned = learners[plan.cases[0]].result.theta
        say(f"Fig. 7: learned {theta_text(*learned)} (case 1) against fixed steps, {n} steps ...")
        rows = experiments.fig7_rows(pool.walk, patient, n, learned)
        outputs.write_csv(CSV_FILES["fig7"], COLUMNS["fig7"], rows)

        say(f"Table 3: the learned gait of each slope and the paper's [1.53, 0.13], {n} steps ...")
        by_slope = {slope: learners[plan.slopes[slope]] for slope in SLOPES_DEG}
        rows = experiments.table3_rows(pool.walk, patient, n, by_slope)
        outputs.write_csv(CSV_FILES["table3"], COLUMNS["table3"], rows)

        say(
            f"cost landscape: {len(settings.grid_k)} x {len(settings.grid_t)} (k, t) grid, "
            f"{settings.grid_steps}-step episodes on {LEARN_SLOPE_DEG:g} deg ..."
        )
        rows = experiments.landscape_rows(pool.walk, patient, settings)
        outputs.write_csv(CSV_FILES["landscape"], COLUMNS["landscape"], rows)

    say("figures, verdicts and report.md ...")
    # From the files as written, as anyone recomputing them from the CSVs would.
    tables = read_tables(outputs.stage)
    png_paths = {}
    for name, plot in PLOTS.items():
        with outputs.writing(PNG_FILES[name]) as path:
            plot(tables, path)
        png_paths[name] = out_dir / PNG_FILES[name]
    found = verdicts(tables)
    elapsed = time.perf_counter() - started
    report_path = out_dir / REPORT_FILE
    lines = stamp(commit, command, quick, elapsed, n_workers)
    with outputs.writing(REPORT_FILE) as path, path.open("w") as f:
        f.write(render_report(tables, found, lines, settings, patient))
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
