"""report.md (``exogait.server.reproduce.report``): a verdict row reads back as written, pipes
and all; the report itself is checked on the quick run (``test_reproduce``)."""

from exogait.server import reproduce as rp


def test_verdict_rows_read_back_as_written() -> None:
    found = [
        rp.Verdict("1", "a | b", "paper", "ours | 3", "holds", "why"),
        rp.Verdict("2b", "c", "p|q", "-", "differs", "because | so"),
    ]
    rows = [rp.verdict_cells(v) for v in found]
    text = "\n".join(
        ["# title", "", "## Verdicts", "", "| claim | x |", "| --- | --- |"]
        + ["| " + " | ".join(r) + " |" for r in rows]
        + ["", "## Table 2", "", "| 9 | after the verdicts |"]
    )
    assert rp.parse_verdict_rows(text) == rows
    assert rows[0][1] == "a \\| b" and rows[1][4] == "**differs**"
