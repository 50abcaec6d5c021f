"""``exogait goal``: the swing-ankle goal of eq. (1)-(2)."""

from __future__ import annotations

import json

import pytest
from test_cli import exogait


def test_goal_json() -> None:
    out = exogait("goal", "--k", "1.53", "--t", "0.13", "--z-com", "0.9", "--slope", "12", "--json")
    assert out.exit_code == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["g_m"] == pytest.approx(0.147)
    assert data["h_m"] == pytest.approx(0.147 * 0.21256, rel=1e-3)


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--k", "nan", "--t", "0.1", "--z-com", "0.9"], "--k"),
        (["--k", "1", "--t", "0.1", "--z-com", "0.9", "--slope", "30"], "--slope"),
        (["--k", "1", "--t", "0.1", "--z-com", "-1"], "--z-com"),
        (["--k", "1.53", "--t", "0.13", "--z-com", "90"], "--z-com"),  # centimetres
        (["--k", "1.53", "--t", "0.13", "--z-com", "0.1"], "--z-com"),
        (["--k", "1e308", "--t", "1e308", "--z-com", "1e-300"], "--k"),  # g overflowed
        (["--k", "1.5", "--t", "0.6", "--z-com", "0.9"], "--t"),
    ],
)
def test_goal_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    out = exogait("goal", *args)  # no traceback: exogait() fails on an exception that escaped
    assert out.exit_code == 2
    assert out.stderr.startswith(f"error: {option}"), out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
