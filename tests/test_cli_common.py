"""What the commands share (``exogait.server.cli.common``): the --weights option of episode
and learn, strict JSON, and outputs replaced whole."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from test_cli import exogait, strict_json

from exogait.server.cli.common import json_text


def test_weights_default_reads_as_fractions_per_cost() -> None:
    for command in ("episode", "learn"):
        text = " ".join(exogait(command, "--help").stdout.split())
        assert "[default: (1/4 each per metre, 1/3 each (w4 = 0) for eq. (7))]" in text, text
        assert "0.333" not in text and "[default: per_metre]" in text


@pytest.mark.parametrize("command", ["episode", "learn"])
def test_weights_are_capped_as_the_api_caps_them(command: str) -> None:
    from exogait.models.limits import MAX_WEIGHT

    args = ["--k0", "2", "--t0", "0.1"] if command == "learn" else ["--steps", "1"]
    out = exogait(command, *args, "--weights", "1e308,1e308,1e308,1e308", "--json")
    assert out.exit_code == 2, out.stdout
    assert out.stderr.startswith("error: --weights"), out.stderr
    assert f"{MAX_WEIGHT:g}" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    out = exogait(
        "episode", "--steps", "1", "--weights", f"{MAX_WEIGHT:g},0,{MAX_WEIGHT:g},0", "--json"
    )
    assert out.exit_code == 0, out.stderr
    assert strict_json(out.stdout)["m"] in (0, 1)


def test_json_output_never_holds_nan_or_infinity() -> None:
    text = json_text({"a": math.nan, "b": [1.0, -math.inf, {"c": math.inf}], "d": 2.5})
    assert strict_json(text) == {"a": None, "b": [1.0, None, {"c": None}], "d": 2.5}


def test_an_output_is_replaced_whole_or_left_as_it_was(tmp_path: Path) -> None:
    from exogait.server.outputs import replacing

    path = tmp_path / "history.csv"
    path.write_text("precious\n")
    with pytest.raises(OSError), replacing(path) as f:  # a full disk, say, halfway
        f.write("half a ")
        raise OSError(28, "No space left on device")
    assert path.read_text() == "precious\n" and [p.name for p in tmp_path.iterdir()] == [path.name]
    with replacing(path) as f:
        f.write("new\n")
    assert path.read_text() == "new\n" and len(list(tmp_path.iterdir())) == 1
    link = tmp_path / "link.csv"  # a link is written through, not replaced by a file
    link.symlink_to(path)
    with replacing(link) as f:
        f.write("through\n")
    assert link.is_symlink() and path.read_text() == "through\n"
