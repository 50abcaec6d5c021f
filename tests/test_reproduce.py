"""``exogait reproduce`` (``exogait.server.reproduce.run``): one quick run, then its files, and
verdicts that follow from the data; bad input, and a run that fails.

The quick run is made once per test session (``quick_run``) and shared with the other
``test_reproduce_*`` files, which import it from here: a run takes about a minute."""

import csv
import math
import re
import time
from pathlib import Path
from typing import Any

import pytest

from exogait.server import reproduce as rp
from exogait.sessions.stamp import VERSION, science_stamp

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SECTIONS = (
    "## Verdicts",
    "## Table 2 / Fig. 6",
    "## Fig. 7",
    "## Table 3",
    "## The cost landscape",
)


_QUICK_RUN: dict[str, Any] = {}


def quick_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The session's one quick run: its directory, ``Report``, progress lines and wall time."""
    if not _QUICK_RUN:
        out = tmp_path_factory.mktemp("repro") / "out"
        messages: list[str] = []
        start = time.perf_counter()
        report = rp.reproduce(out, quick=True, workers=2, progress=messages.append)
        _QUICK_RUN.update(
            out=out, report=report, messages=messages, wall_s=time.perf_counter() - start
        )
    return _QUICK_RUN


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return quick_run(tmp_path_factory)


@pytest.fixture(scope="module")
def tables(run):
    return rp.read_tables(run["out"])


def section(text: str, heading: str) -> str:
    """The text of the report section starting with ``heading``, up to the next section."""
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start : end if end >= 0 else len(text)]


def table_rows(block: str) -> list[list[str]]:
    """Data rows of the first markdown table in ``block``, cells split on unescaped pipes."""
    rows, seen_header = [], False
    for line in block.splitlines():
        if not line.startswith("|"):
            if seen_header and rows:
                break
            continue
        if re.fullmatch(r"\|( --- \|)+", line):
            continue
        if not seen_header:
            seen_header = True
            continue
        cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
        rows.append([c.strip().replace("\\|", "|") for c in cells])
    return rows


@pytest.mark.slow
def test_quick_run_is_quick_and_reports_progress(run) -> None:
    assert run["wall_s"] < 180
    text = "\n".join(run["messages"])
    for stage in ("Table 2", "update 0/4", "Fig. 7", "Table 3", "cost landscape", "report.md"):
        assert stage in text, stage


@pytest.mark.slow
def test_report_has_every_table(run) -> None:
    text = (run["out"] / rp.REPORT_FILE).read_text()
    for heading in SECTIONS:
        assert heading in text, heading
    assert len(table_rows(section(text, "## Verdicts"))) == 6
    table2 = table_rows(section(text, "## Table 2 / Fig. 6"))
    assert [r[0].split(":")[0] for r in table2] == ["1", "2", "3", "4"]
    assert all("[1.53, 0.13]" in r for r in table2)  # the paper's number beside ours
    assert all("660 N -> 360 N" in r for r in table2)
    fig7 = table_rows(section(text, "## Fig. 7"))
    assert [r[0] for r in fig7[1:7]] == [f"fixed {g:.2f} m" for g in rp.FIXED_STEPS_M]
    assert fig7[0][0].startswith("learned")
    table3 = table_rows(section(text, "## Table 3"))
    assert [r[0] for r in table3] == ["6 deg", "12 deg", "18 deg"]
    assert [r[4] for r in table3] == ["283.4", "325.2", "408.7"]
    assert [r[6] for r in table3] == ["10/10", "10/10", "9/10"]
    landscape = table_rows(section(text, "## The cost landscape"))
    assert landscape[0][0] == "best grid point"


@pytest.mark.slow
def test_report_is_stamped(run) -> None:
    text = (run["out"] / rp.REPORT_FILE).read_text()
    assert f"**exogait version**: {VERSION}" in text
    assert f"**software stamp**: {science_stamp()}" in text
    assert re.search(r"\*\*git commit\*\*: ([0-9a-f]{40}|unknown)", text)
    assert f"`exogait reproduce --out {run['out']} --quick --workers 2`" in text
    assert re.search(r"\*\*date\*\*: \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", text)
    assert run["report"].command == f"exogait reproduce --out {run['out']} --quick --workers 2"


@pytest.mark.slow
def test_every_png_exists_is_a_png_and_is_linked(run) -> None:
    text = (run["out"] / rp.REPORT_FILE).read_text()
    assert set(run["report"].png_paths) == set(rp.PNG_FILES)
    for name, filename in rp.PNG_FILES.items():
        path = run["out"] / filename
        assert run["report"].png_paths[name] == path
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC, filename
        assert len(data) > 20_000, filename  # a drawn figure, not an empty canvas
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        assert width >= 600 and height >= 400, filename
        assert f"]({filename})" in text, filename


@pytest.mark.slow
def test_every_csv_parses_with_the_expected_rows(run) -> None:
    out = run["out"]
    expected_rows = {
        "table2": 4,
        "fig7": 1 + len(rp.FIXED_STEPS_M) + 1,
        "table3": 3,
        "landscape": len(rp.QUICK.grid_k) * len(rp.QUICK.grid_t),
    }
    columns = {
        "table2": rp.TABLE2_COLUMNS,
        "fig6": rp.FIG6_COLUMNS,
        "fig7": rp.FIG7_COLUMNS,
        "table3": rp.TABLE3_COLUMNS,
        "landscape": rp.LANDSCAPE_COLUMNS,
    }
    text_columns = {"label", "kind", "fall", "stop_reason", "learn_stop_reason"}
    for name, filename in rp.CSV_FILES.items():
        with (out / filename).open(newline="") as f:
            rows = list(csv.DictReader(f))
        assert tuple(rows[0].keys()) == columns[name], name
        if name in expected_rows:
            assert len(rows) == expected_rows[name], name
        for row in rows:
            for key, value in row.items():
                if key not in text_columns and value != "":
                    assert math.isfinite(float(value)), (name, key, value)


@pytest.mark.slow
def test_fig6_history_covers_every_update_and_matches_table2(tables) -> None:
    for row in tables["table2"]:
        hist = [r for r in tables["fig6"] if r["case"] == row["case"]]
        assert [int(r["update"]) for r in hist] == list(range(int(row["updates_run"]) + 1))
        assert int(row["updates_run"]) <= rp.QUICK.n_updates
        assert (float(hist[0]["k"]), float(hist[0]["t"])) == (float(row["k0"]), float(row["t0"]))
        # The learned gait is the best evaluated one (the first of equal costs), not the last.
        best = min(hist, key=lambda r: float(r["cost"]))
        learned = (float(row["learned_k"]), float(row["learned_t"]))
        assert (float(best["k"]), float(best["t"])) == learned
        assert float(best["cost"]) == float(row["learned_cost"])
        converge = rp.updates_to_converge(
            [float(r["cost"]) for r in hist],
            [int(r["stable_steps"]) for r in hist],
            int(row["n_steps"]),
        )
        assert converge == int(row["updates_to_converge"])


@pytest.mark.slow
def test_fig7_uses_case_1s_learned_gait_and_table3_reuses_case_1_at_12_deg(tables) -> None:
    case1 = next(r for r in tables["table2"] if r["case"] == "1")
    learned = next(r for r in tables["fig7"] if r["kind"] == "learned")
    assert float(learned["k"]) == float(case1["learned_k"])
    assert float(learned["t"]) == float(case1["learned_t"])
    at12 = next(r for r in tables["table3"] if float(r["slope_deg"]) == 12.0)
    assert float(at12["learned_k"]) == float(case1["learned_k"])
    assert int(at12["n_steps"]) == rp.QUICK.compare_steps == int(learned["n_steps"])


@pytest.mark.slow
def test_each_verdict_in_the_report_follows_from_the_csvs(run, tables) -> None:
    text = (run["out"] / rp.REPORT_FILE).read_text()
    rows = table_rows(section(text, "## Verdicts"))
    recomputed = rp.verdicts(tables)
    assert [r[0] for r in rows] == [v.claim for v in recomputed] == ["1", "1b", "2", "2b", "3", "4"]
    for row, v in zip(rows, recomputed, strict=True):
        assert row[4] == f"**{v.verdict}**"
        assert v.verdict in {"holds", "differs"}
        assert row[3] == v.ours
        assert row[5] == v.reason
    assert run["report"].verdicts == recomputed


# --- bad input -----------------------------------------------------------------------------------


def test_out_dir_that_is_a_file_is_a_value_error_naming_it(tmp_path: Path) -> None:
    target = tmp_path / "report.txt"
    target.write_text("keep me")
    with pytest.raises(ValueError, match=r"out_dir .*report\.txt"):
        rp.reproduce(target, quick=True, workers=1)
    assert target.read_text() == "keep me"
    with pytest.raises(ValueError, match="out_dir"):
        rp.reproduce(target / "sub", quick=True, workers=1)


@pytest.mark.parametrize("workers", [0, -1, 1.5, True])
def test_bad_workers_is_a_value_error_before_any_file(tmp_path: Path, workers) -> None:
    out = tmp_path / "never"
    with pytest.raises(ValueError, match="workers"):
        rp.reproduce(out, quick=True, workers=workers)
    assert not out.exists()


@pytest.mark.slow
def test_a_run_that_fails_leaves_an_earlier_runs_files_as_they_were(tmp_path: Path) -> None:
    """Its files replace the earlier ones only all together, at the end: a run stopped (a
    full disk, Ctrl-C) after its CSVs were written leaves no mix of two runs."""
    out = tmp_path / "rep"
    out.mkdir()
    (out / rp.REPORT_FILE).write_text("the earlier report")
    (out / rp.CSV_FILES["table2"]).write_text("the earlier table")

    class Stop(Exception):
        pass

    def progress(message: str) -> None:
        if message.startswith("Fig. 7"):  # this run's Table 2 CSV is written by now
            raise Stop

    with pytest.raises(Stop):
        rp.reproduce(out, quick=True, workers=2, progress=progress)
    assert (out / rp.REPORT_FILE).read_text() == "the earlier report"
    assert (out / rp.CSV_FILES["table2"]).read_text() == "the earlier table"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [rp.REPORT_FILE, rp.CSV_FILES["table2"]]
    )  # nothing else: no staged files left behind


def test_default_command_is_the_cli_line_of_the_run() -> None:
    assert rp.default_command(Path("rep"), False, None) == "exogait reproduce --out rep"
    assert (
        rp.default_command(Path("/tmp/r"), True, 3)
        == "exogait reproduce --out /tmp/r --quick --workers 3"
    )
