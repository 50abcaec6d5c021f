"""The ``exogait`` console script, run as a real subprocess."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXOGAIT = str(Path(sys.executable).with_name("exogait"))


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([EXOGAIT, *args], capture_output=True, text=True, timeout=120)


def test_help_lists_commands() -> None:
    out = run("--help")
    assert out.returncode == 0
    assert "goal" in out.stdout


def test_goal_json() -> None:
    out = run("goal", "--k", "1.53", "--t", "0.13", "--z-com", "0.9", "--slope", "12", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["g_m"] == pytest.approx(0.147)
    assert data["h_m"] == pytest.approx(0.147 * 0.21256, rel=1e-3)


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--k", "nan", "--t", "0.1", "--z-com", "0.9"], "k"),
        (["--k", "1", "--t", "0.1", "--z-com", "0.9", "--slope", "30"], "--slope"),
        (["--k", "1", "--t", "0.1", "--z-com", "-1"], "--z-com"),
    ],
)
def test_goal_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    out = run("goal", *args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert option in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
