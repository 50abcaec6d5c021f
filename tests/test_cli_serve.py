"""``exogait serve``: the options it refuses, from the command line or the environment, before
it touches the database. (A real server's tests: tests/api/test_serve_process.py, test_web.py.)"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
from test_cli import exogait, exogait_main

from exogait.server.bench.learning import free_port


def test_serve_refuses_options_it_could_not_honour(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each is a one-line error naming the option, before the database is touched: never a
    traceback, never an option quietly ignored or replaced."""
    db, port = str(tmp_path / "x.sqlite3"), free_port()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        for args, message in (
            (["--live-port", str(port)], f"--live-port: {port} is --port already"),
            (["--live-port", str(busy)], f"--live-port: cannot listen on 127.0.0.1:{busy}"),
            (["--no-live", "--live-port", str(free_port())], "--live-port: there is no live"),
            (["--workers", "99"], "--workers must be in [1, "),
            (["--forwarded-allow-ips", "proxy.local"], "--forwarded-allow-ips: 'proxy.local' is"),
            (["--forwarded-allow-ips", " , "], "--forwarded-allow-ips: give at least one"),
        ):
            out = exogait("serve", "--port", str(port), "--db", db, *args)
            assert out.exit_code == 2, (args, out.stderr)
            assert out.stderr.startswith(f"error: {message}"), (args, out.stderr)
            assert len(out.stderr.splitlines()) == 1
    # The same options from the environment (a container's -e): the error names the variable.
    for env, message in (
        ({"EXOGAIT_WORKERS": "99"}, "EXOGAIT_WORKERS must be in [1, "),
        ({"EXOGAIT_QUEUE_SIZE": "0"}, "EXOGAIT_QUEUE_SIZE must be >= 1, got 0"),
        ({"EXOGAIT_FORWARDED_ALLOW_IPS": "proxy.local"}, "EXOGAIT_FORWARDED_ALLOW_IPS: 'proxy"),
        ({"EXOGAIT_WORKERS": ""}, "EXOGAIT_WORKERS is set but empty"),  # never the default
        ({"EXOGAIT_WORKERS": "two"}, "Invalid value for '--workers' (env var: 'EXOGAIT_WORK"),
    ):
        # Through main: a value Click cannot read is a usage error, which main words in a line.
        out = exogait_main("serve", "--port", str(port), "--db", db, env=env,
                           monkeypatch=monkeypatch)  # fmt: skip
        assert out.returncode == 2, (env, out.stderr)
        assert out.stderr.startswith(f"error: {message}"), (env, out.stderr)
        assert len(out.stderr.splitlines()) == 1
    assert not Path(db).exists()
