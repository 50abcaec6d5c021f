"""The ``exogait`` root app and ``main``, the console script; and the in-process runners the
other ``test_cli_*.py`` files use.

Commands run in this process (Typer's ``CliRunner``): a process each would cost seconds of
imports. ``main`` runs here too, for its one-line usage errors; the real console script runs as
a subprocess only to show that it is ``main``, with its exit codes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

from exogait.server.cli import app, main
from exogait.sessions.db import HEAD_REVISION

EXOGAIT = str(Path(sys.executable).with_name("exogait"))


def exogait(*args: str, env: dict[str, str | None] | None = None) -> Result:
    """A command run in this process; ``env`` adds to (None: removes from) the environment.

    An exception that escaped the command would be a traceback at a terminal: a failure."""
    result = CliRunner().invoke(app, list(args), env=env)
    escaped = result.exception is not None and not isinstance(result.exception, SystemExit)
    assert not escaped, f"a traceback: {result.exception!r}\n{result.stderr}"
    return result


@dataclass
class Exited:
    """What ``main`` did: its exit code and what it printed."""

    returncode: int
    stdout: str
    stderr: str


def exogait_main(
    *args: str, env: dict[str, str | None] | None = None, monkeypatch: pytest.MonkeyPatch
) -> Exited:
    """``main``, the console script's function, run in this process on ``args``."""
    runner = CliRunner()
    monkeypatch.setattr(sys, "argv", ["exogait", *args])
    with runner.isolation(env=env) as (out, err, _):
        try:
            main()
        except SystemExit as stop:
            code = stop.code
        sys.stdout.flush()
        sys.stderr.flush()
        printed = out.getvalue().decode(), err.getvalue().decode()
    assert isinstance(code, int)
    return Exited(code, *printed)


def strict_json(text: str) -> object:
    """JSON as the standard has it: NaN and Infinity (which json.dumps writes) are errors."""

    def reject(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=reject)


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("episode", "--bogus"), "No such option: --bogus"),
        (("episode", "--k", "abc"), "'--k'"),
        (("episode", "--k"), "Option '--k' requires an argument"),
        (("goal",), "Missing option '--k'"),
        (("users", "add"), "Missing argument"),
    ],
)
def test_usage_errors_are_one_line_too(
    args: tuple[str, ...], says: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = exogait_main(*args, monkeypatch=monkeypatch)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith("error: ") and says in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


@pytest.mark.parametrize(
    ("args", "code", "says"),
    [
        (("episode", "--bogus"), 2, "error: No such option: --bogus"),  # Click's, in one line
        (("goal", "--k", "9", "--t", "0.1", "--z-com", "0.9"), 2, "error: --k must be in"),
        (("db", "status"), 1, "no schema yet"),  # a command's own code, returned by main
        (("--version",), 0, "exogait "),
    ],
)
def test_the_console_script_is_main_with_its_exit_codes(
    args: tuple[str, ...], code: int, says: str, tmp_path: Path
) -> None:
    """The installed ``exogait``, a real process: the one test of the entry point itself."""
    db = ["--db", str(tmp_path / "x.sqlite3")] if args[0] == "db" else []
    out = subprocess.run([EXOGAIT, *args, *db], capture_output=True, text=True, timeout=120)
    assert out.returncode == code, out.stderr
    assert "Traceback" not in out.stderr
    assert says in (out.stderr if code == 2 else out.stdout), (out.stdout, out.stderr)
    if code == 1:
        assert out.stdout.endswith(f"gives it {HEAD_REVISION}\n")


def test_help_lists_commands() -> None:
    out = exogait("--help")
    assert out.exit_code == 0
    assert "goal" in out.stdout


@pytest.mark.parametrize("group", [[], ["bench"], ["users"], ["db"]])
def test_help_lists_each_command_with_a_whole_sentence(group: list[str]) -> None:
    out = exogait(*group, "--help")
    lines = out.stdout.split("Commands:\n")[1].strip().splitlines()
    assert len(lines) >= 2
    for line in lines:
        command, summary = line.split(maxsplit=1)
        # Click cuts a summary at its first full stop ("Fig. 6") or past ~60 characters ("...").
        assert summary.endswith(".") and not summary.endswith("..."), line
