"""``exogait reproduce``: one quick run, then its files, and verdicts that follow from the data."""

import copy
import csv
import math
import re
import time
from pathlib import Path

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


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    messages: list[str] = []
    start = time.perf_counter()
    report = rp.reproduce(out, quick=True, workers=2, progress=messages.append)
    return {
        "out": out,
        "report": report,
        "messages": messages,
        "wall_s": time.perf_counter() - start,
    }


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


def test_quick_run_is_quick_and_reports_progress(run) -> None:
    assert run["wall_s"] < 180
    text = "\n".join(run["messages"])
    for stage in ("Table 2", "update 0/4", "Fig. 7", "Table 3", "cost landscape", "report.md"):
        assert stage in text, stage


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


def test_report_is_stamped(run) -> None:
    text = (run["out"] / rp.REPORT_FILE).read_text()
    assert f"**exogait version**: {VERSION}" in text
    assert f"**software stamp**: {science_stamp()}" in text
    assert re.search(r"\*\*git commit\*\*: ([0-9a-f]{40}|unknown)", text)
    assert f"`exogait reproduce --out {run['out']} --quick --workers 2`" in text
    assert re.search(r"\*\*date\*\*: \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", text)
    assert run["report"].command == f"exogait reproduce --out {run['out']} --quick --workers 2"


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


def test_fig7_uses_case_1s_learned_gait_and_table3_reuses_case_1_at_12_deg(tables) -> None:
    case1 = next(r for r in tables["table2"] if r["case"] == "1")
    learned = next(r for r in tables["fig7"] if r["kind"] == "learned")
    assert float(learned["k"]) == float(case1["learned_k"])
    assert float(learned["t"]) == float(case1["learned_t"])
    at12 = next(r for r in tables["table3"] if float(r["slope_deg"]) == 12.0)
    assert float(at12["learned_k"]) == float(case1["learned_k"])
    assert int(at12["n_steps"]) == rp.QUICK.compare_steps == int(learned["n_steps"])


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


# --- the verdicts are computed: changing the data changes them ---------------------------------


def claim(tables, name: str) -> rp.Verdict:
    return next(v for v in rp.verdicts(tables) if v.claim == name)


def test_claim_1_convergence_follows_final_stability(tables) -> None:
    t = copy.deepcopy(tables)
    for r in t["table2"]:
        r["learned_stable_steps"] = r["n_steps"]
        r["updates_to_converge"] = "3"
    assert claim(t, "1").verdict == "holds"
    t["table2"][2]["learned_stable_steps"] = "0"
    v = claim(t, "1")
    assert v.verdict == "differs" and "case 3" in v.reason
    t["table2"][2]["learned_stable_steps"] = t["table2"][2]["n_steps"]
    t["table2"][0]["updates_to_converge"] = "21"
    assert claim(t, "1").verdict == "differs"


def test_claim_1b_load_falls_only_for_starts_that_walk(tables) -> None:
    t = copy.deepcopy(tables)
    for r in t["table2"]:
        r["first_stable_steps"] = r["n_steps"]
        r["first_crutch_load_n"] = "660"
        r["learned_crutch_load_n"] = "360"
    assert claim(t, "1b").verdict == "holds"
    t["table2"][1]["learned_crutch_load_n"] = "700"
    assert claim(t, "1b").verdict == "differs"
    for r in t["table2"]:
        r["first_stable_steps"] = "0"
    assert claim(t, "1b").verdict == "differs"


def set_fixed(t, load: float, m: int | None = None) -> None:
    for r in t["fig7"]:
        if r["kind"] == "fixed":
            r["crutch_load_n"] = str(load)
            r["stable_steps"] = r["n_steps"] if m is None else str(m)


def test_claim_2_learned_beats_every_stable_fixed_step(tables) -> None:
    t = copy.deepcopy(tables)
    learned = next(r for r in t["fig7"] if r["kind"] == "learned")
    learned["stable_steps"] = learned["n_steps"]
    learned["crutch_load_n"] = "300"
    set_fixed(t, 550.0)
    assert claim(t, "2").verdict == "holds"
    set_fixed(t, 250.0)
    assert claim(t, "2").verdict == "differs"
    set_fixed(t, 250.0, m=2)  # cheaper fixed steps that fall do not count
    assert claim(t, "2").verdict == "holds"
    learned["stable_steps"] = "3"
    assert claim(t, "2").verdict == "differs"


def test_claim_2b_follows_the_015_step(tables) -> None:
    t = copy.deepcopy(tables)
    row = next(r for r in t["fig7"] if r["label"] == "fixed 0.15 m")
    row["stable_steps"] = "2"
    assert claim(t, "2b").verdict == "holds"
    row["stable_steps"] = row["n_steps"]
    assert claim(t, "2b").verdict == "differs"


def test_claim_3_load_rises_with_slope(tables) -> None:
    t = copy.deepcopy(tables)
    for r, load in zip(t["table3"], ("283.4", "325.2", "408.7"), strict=True):
        r["crutch_load_n"] = load
    assert claim(t, "3").verdict == "holds"
    t["table3"][1]["crutch_load_n"] = "500"
    assert claim(t, "3").verdict == "differs"
    t["table3"][1]["crutch_load_n"] = "325.2"
    t["table3"][2]["crutch_load_n"] = ""  # no stable step on 18 degrees
    v = claim(t, "3")
    assert v.verdict == "differs" and "18" in v.reason


def test_claim_4_step_length_against_the_papers(tables) -> None:
    t = copy.deepcopy(tables)
    for r in t["table2"]:
        r["learned_stable_steps"] = r["n_steps"]
        r["learned_g_m"] = "0.15"
    assert claim(t, "4").verdict == "holds"
    t["table2"][3]["learned_g_m"] = "0.06"
    v = claim(t, "4")
    assert v.verdict == "differs" and "1 of 4" in v.reason
    t["table2"][3]["learned_stable_steps"] = "0"  # a gait that falls is not an optimum
    assert claim(t, "4").verdict == "holds"


def test_updates_to_converge_rule() -> None:
    assert rp.updates_to_converge([5.0, 3.0, 0.10, 0.104, 0.1], [0, 2, 6, 6, 6], 6) == 2
    assert rp.updates_to_converge([0.2, 0.106, 0.1], [6, 6, 6], 6) == 2  # 6% above the best
    assert rp.updates_to_converge([0.2, 0.104, 0.1], [6, 6, 6], 6) == 1  # within 5%
    assert rp.updates_to_converge([0.1, 0.2, 0.1], [6, 6, 6], 6) == 0  # a later stray
    assert rp.updates_to_converge([0.1, 3.0, 0.1], [5, 3, 6], 6) == 2  # first stable one
    assert rp.updates_to_converge([0.3, 0.1, 2.0], [6, 6, 3], 6) == 1  # the last fell
    assert rp.updates_to_converge([5.0, 4.0, 4.0], [0, 1, 1], 6) == 2  # never stable: stop
    with pytest.raises(ValueError):
        rp.updates_to_converge([], [], 6)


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
