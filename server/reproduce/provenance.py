"""What a report says about the code and the run that made it: the exogait version, the
science stamp, the git commit (and whether the layer folders had uncommitted changes), the
command, the date and the wall time."""

from __future__ import annotations

import subprocess
from datetime import UTC, datetime
from pathlib import Path

import exogait.models as models_package
from exogait.sessions.stamp import VERSION, science_stamp

SOURCE_ROOT = Path(models_package.__file__).resolve().parents[1]
"""The checkout (or site-packages) holding the layer folders: found from ``models``, a layer
folder at the top, not from this file, which sits deeper."""
SOURCE_FOLDERS = ("models", "sessions", "web", "server")


def _git(*args: str) -> str | None:
    """``git``'s output in ``SOURCE_ROOT``; None if there is no git or no checkout."""
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=SOURCE_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def source_commit() -> str:
    """The commit of the code that runs, marked when the layer folders differ from it."""
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return "unknown (not a git checkout)"
    # The package's own files, untracked ones included: they are the code that ran. A
    # status that failed (or timed out on a loaded machine) says nothing about them: it is
    # not taken for a clean tree.
    dirty = _git("status", "--porcelain", "--", *SOURCE_FOLDERS)
    if dirty is None:
        return commit + " (whether the layer folders had uncommitted changes is unknown)"
    return commit + (f" (with uncommitted changes in {', '.join(SOURCE_FOLDERS)})" if dirty else "")


def stamp(commit: str, command: str, quick: bool, elapsed_s: float, workers: int) -> dict[str, str]:
    """The report's stamp lines, in order: ``commit`` as taken when the run started."""
    return {
        "exogait version": VERSION,
        "software stamp": science_stamp(),
        "git commit": commit,
        "command": f"`{command}`",
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "mode": "quick (smaller: every table, fewer updates and grid points)" if quick else "full",
        "wall time": f"{elapsed_s:.0f} s on {workers} worker process(es)",
    }
