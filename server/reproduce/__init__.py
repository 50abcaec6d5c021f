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

Layering: this package only orchestrates (``models`` for the science, ``runner.EpisodePool``
and ``runner.LearningJob`` for the episodes); the CLI command is a thin wrapper around
``reproduce``. Its modules, in the order a run uses them:

- ``settings``: the run's size (``FULL``, ``QUICK``), the experiments' inputs, the paper's numbers;
- ``learning``: the PI^2 runs (Table 2, Table 3's slopes) and their Table 2 / Fig. 6 rows;
- ``experiments``: Fig. 7, Table 3 and the landscape, pure functions over a ``walk`` callable;
- ``convergence``: the rule for Table 2's updates to converge;
- ``tables``: the CSV files, their columns, and reading them back (``read_tables``);
- ``staging``: the files staged and moved into place together;
- ``claims``: the paper's claims and their verdicts (``verdicts``);
- ``plots``: the figures; ``report``: report.md; ``provenance``: its stamp;
- ``run``: ``reproduce`` itself.
"""

from exogait.server.reproduce.claims import STEP_TOLERANCE_M, Verdict, verdicts
from exogait.server.reproduce.convergence import CONVERGE_BAND, updates_to_converge
from exogait.server.reproduce.plots import PNG_FILES, plot_fig6, plot_fig7, plot_landscape
from exogait.server.reproduce.provenance import SOURCE_FOLDERS, SOURCE_ROOT
from exogait.server.reproduce.report import (
    REPORT_FILE,
    parse_verdict_rows,
    render_report,
    verdict_cells,
)
from exogait.server.reproduce.run import Report, default_command, reproduce
from exogait.server.reproduce.settings import (
    FIXED_STEPS_M,
    FULL,
    LEARN_SLOPE_DEG,
    PAPER_FIG7_GAIN_N,
    PAPER_LOAD_END_N,
    PAPER_LOAD_START_N,
    PAPER_MAX_UPDATES,
    PAPER_STEP_M,
    PAPER_TABLE3,
    PAPER_THETA,
    QUICK,
    SLOPES_DEG,
    TABLE2_STARTS,
    Settings,
)
from exogait.server.reproduce.tables import (
    CSV_FILES,
    FIG6_COLUMNS,
    FIG7_COLUMNS,
    LANDSCAPE_COLUMNS,
    TABLE2_COLUMNS,
    TABLE3_COLUMNS,
    Tables,
    read_tables,
    ridge_z_com_m,
)

__all__ = [
    "CONVERGE_BAND",
    "CSV_FILES",
    "FIG6_COLUMNS",
    "FIG7_COLUMNS",
    "FIXED_STEPS_M",
    "FULL",
    "LANDSCAPE_COLUMNS",
    "LEARN_SLOPE_DEG",
    "PAPER_FIG7_GAIN_N",
    "PAPER_LOAD_END_N",
    "PAPER_LOAD_START_N",
    "PAPER_MAX_UPDATES",
    "PAPER_STEP_M",
    "PAPER_TABLE3",
    "PAPER_THETA",
    "PNG_FILES",
    "QUICK",
    "REPORT_FILE",
    "SLOPES_DEG",
    "SOURCE_FOLDERS",
    "SOURCE_ROOT",
    "STEP_TOLERANCE_M",
    "TABLE2_COLUMNS",
    "TABLE2_STARTS",
    "TABLE3_COLUMNS",
    "Report",
    "Settings",
    "Tables",
    "Verdict",
    "default_command",
    "parse_verdict_rows",
    "plot_fig6",
    "plot_fig7",
    "plot_landscape",
    "read_tables",
    "render_report",
    "reproduce",
    "ridge_z_com_m",
    "updates_to_converge",
    "verdict_cells",
    "verdicts",
]
