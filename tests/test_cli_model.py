"""``exogait model``: a patient's HEHA model as MJCF."""

from __future__ import annotations

from pathlib import Path

from test_cli import exogait


def test_model_writes_mjcf_that_mujoco_loads(tmp_path: Path) -> None:
    import mujoco

    xml = tmp_path / "heha.xml"
    out = exogait(
        "model",
        "--patient-mass",
        "75",
        "--patient-height",
        "1.75",
        "--slope",
        "12",
        "--xml",
        str(xml),
    )
    assert out.exit_code == 0, out.stderr
    assert mujoco.MjModel.from_xml_path(str(xml)).nu == 8
    out = exogait("model", "--slope", "40", "--xml", str(xml))
    assert out.exit_code == 2 and "--slope" in out.stderr
    out = exogait("model", "--xml", str(tmp_path))
    assert out.exit_code == 2 and "directory" in out.stderr


def test_model_checks_out_before_the_work() -> None:
    out = exogait("model", "--xml", "/nonexistent/dir/heha.xml")
    assert out.exit_code == 2 and out.stderr.startswith("error: --xml: cannot write /nonexistent")
