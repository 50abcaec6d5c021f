"""``exogait reproduce``: its refusals, before any work (the reproduction itself is tested in
test_reproduce*.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_cli import exogait


def test_reproduce_bad_input(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    for args, option in (
        (["--out", str(afile)], "--out"),
        (["--out", str(afile / "sub")], "--out"),
        (["--out", str(tmp_path / "r"), "--workers", "0"], "--workers"),
    ):
        out = exogait("reproduce", "--quick", *args)
        assert out.exit_code == 2, out.stderr
        assert out.stderr.startswith(f"error: {option}"), out.stderr
        assert len(out.stderr.strip().splitlines()) == 1


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_reproduce_checks_every_output_before_any_work(tmp_path: Path) -> None:
    (tmp_path / "report.md").mkdir()  # the report, written last, could not be
    missing = tmp_path / "no" / "such"  # a mistyped path: nothing is made
    cases = (("/proc", "/proc"), (str(tmp_path), "report.md"), (str(missing), str(missing.parent)))
    for out_dir, named in cases:
        out = exogait("reproduce", "--quick", "--workers", "1", "--out", out_dir)
        assert out.exit_code == 2, out.stderr
        assert out.stderr.startswith("error: --out "), out.stderr
        assert named in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]  # no probe file left behind
