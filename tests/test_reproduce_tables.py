"""The CSV files (``exogait.server.reproduce.tables``) and their staging
(``exogait.server.reproduce.staging``): cells, reading them back, and a run's files moved into
place together or not at all."""

from pathlib import Path

import pytest

from exogait.server import reproduce as rp
from exogait.server.reproduce import tables
from exogait.server.reproduce.staging import StagedOutputs


def test_cells_keep_full_precision_and_no_value_is_empty() -> None:
    assert [tables.cell(x) for x in (0.1 + 0.2, None, float("nan"), True, False, 3, "a")] == [
        "0.30000000000000004", "", "", "1", "0", "3", "a",
    ]  # fmt: skip
    row = {"x": "0.30000000000000004", "y": " ", "m": "4", "n": "4"}
    assert tables.num(row, "x") == 0.1 + 0.2
    assert tables.num(row, "y") is None
    assert tables.stable(row, "m", "n")
    assert tables.fmt(None) == tables.fmt(float("inf")) == "-"
    assert tables.theta_text(1.5, None) == "[1.500, -]"


def write_all(outputs: StagedOutputs, value: float) -> None:
    for name, filename in rp.CSV_FILES.items():
        columns = tables.COLUMNS[name]
        outputs.write_csv(filename, columns, [[value] * len(columns)])


def test_staged_tables_read_back_once_committed(tmp_path: Path) -> None:
    outputs = StagedOutputs(tmp_path)
    write_all(outputs, 0.25)
    assert not any(p.is_file() for p in tmp_path.iterdir())  # staged, not in place yet
    assert tables.read_tables(outputs.stage)["fig7"][0]["kind"] == "0.25"
    outputs.commit()
    read = tables.read_tables(tmp_path)
    assert set(read) == set(rp.CSV_FILES)
    for name, rows in read.items():
        assert rows == [dict.fromkeys(tables.COLUMNS[name], "0.25")]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(rp.CSV_FILES.values())


def test_discarded_files_leave_the_earlier_ones(tmp_path: Path) -> None:
    first = StagedOutputs(tmp_path)
    write_all(first, 1.0)
    first.commit()
    second = StagedOutputs(tmp_path)
    write_all(second, 2.0)
    second.discard()
    assert tables.read_tables(tmp_path)["table2"][0]["case"] == "1.0"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(rp.CSV_FILES.values())


def test_a_file_that_cannot_be_written_is_a_value_error_naming_out_dir(tmp_path: Path) -> None:
    outputs = StagedOutputs(tmp_path)
    (outputs.stage / "x.csv").mkdir()  # in the way of the file, even for root
    with pytest.raises(ValueError, match=rf"out_dir {tmp_path}: cannot write x\.csv: "):
        outputs.write_csv("x.csv", ["a"], [])
    outputs.discard()
