"""Helpers for tests that run `exogait serve` as a real process (the API and the live view)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from exogait.server.bench.learning import free_port
from exogait.sessions import open_database
from exogait.sessions.users import create_user

EXOGAIT = str(Path(sys.executable).with_name("exogait"))


def until(condition: Callable[[], object], seconds: float, what: str) -> None:
    """Wait until ``condition()`` holds; fail naming ``what`` after ``seconds``."""
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def add_user(db_url: str, name: str, role: str) -> str:
    """A user of the database (migrated first if new) and their API token, made here rather
    than by ``exogait users add`` (its own tests are in test_cli_users.py): a fixture makes up to
    three per test, and a process each would cost seconds."""
    database = open_database(db_url)
    try:
        return create_user(database, name, role)[1]
    finally:
        database.close()


def copy_sqlite(template: Path, path: Path) -> str:
    """A copy at ``path`` of a migrated SQLite file (conftest's ``sqlite_template``: one file,
    no -wal), its owner's alone as one ``open_database`` makes; its URL. ``open_database`` on
    it then migrates nothing: a few milliseconds, not a third of a second."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with open(fd, "wb") as out, open(template, "rb") as source:
        shutil.copyfileobj(source, out)
    return f"sqlite:///{path}"


@dataclass
class Server:
    db_url: str
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen | None = None
    queue_size: int = 8
    extra_args: tuple[str, ...] = ()
    own_group: bool = False
    """In a process group of its own, as under a terminal or a service manager: a signal
    to the group (``signal_group``) reaches its worker processes too."""

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def output(self) -> str:
        """What the server printed and logged so far."""
        self._log.flush()
        with open(self._log.name) as f:
            return f.read()

    def start(self) -> None:
        # Open for the server's life (closed, and removed, when the Server is collected).
        self._log = tempfile.NamedTemporaryFile("w", prefix="exogait-serve-", suffix=".log")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [
                EXOGAIT,
                "serve",
                "--port",
                str(self.port),
                "--db",
                self.db_url,
                "--workers",
                "2",
                "--queue-size",
                str(self.queue_size),
                *self.extra_args,
            ],
            # A file, not a pipe: a pipe nobody reads would stall the server once its log
            # (a line per job queued, run and ended) filled the pipe's buffer.
            stdout=self._log,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=self.own_group,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"exogait serve exited: {self.output()}")
            try:
                if httpx.get(f"{self.url}/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()  # not left running, holding its port and the database's lease
        raise RuntimeError(f"exogait serve did not answer /health in 60 s: {self.output()}")

    def signal_group(self, signum: int) -> None:
        """Send ``signum`` to the server's whole process group (needs ``own_group``)."""
        assert self.own_group and self.proc is not None
        os.killpg(self.proc.pid, signum)

    def kill(self) -> None:
        if self.proc and self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.kill()
