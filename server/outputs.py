"""Output files: a check that one can be written, made before the work whose results it will
hold, and writing one whole or not at all.

A learning job or a reproduction runs for seconds to minutes; to find only then that its output
cannot be written loses the results. The check opens or creates the file rather than read
permission bits, which do not tell: root passes every permission test, yet cannot create a file
in /proc or on a read-only mount. A disk that fills up during the work is still found only
when the output is written: ``replacing`` then leaves the file as it was, never half written.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


def check_file(path: Path) -> None:
    """Raise ``OSError`` unless ``replacing`` can write the file ``path``: its directory exists
    and takes a new file (made and removed again), and the file, if there, opens for
    appending (which leaves it as it was)."""
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "it is a directory", str(path))
    if not path.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, "no such directory", str(path.parent))
    if path.exists():
        with path.open("a"):
            pass
        if not _regular(path):  # written in place: the directory need take nothing
            return
    fd, temp = _temp_beside(path)
    os.close(fd)
    os.unlink(temp)


def _temp_beside(path: Path) -> tuple[int, str]:
    """A new hidden file in ``path``'s directory, where ``replacing`` writes before it
    replaces ``path`` (so ``check_file`` tries the same)."""
    return tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")


def _regular(path: Path) -> bool:
    """A plain file, not a link (to stdout, say), a pipe or a device: one to replace."""
    return path.is_file() and not path.is_symlink()


@contextlib.contextmanager
def replacing(path: Path, newline: str | None = None) -> Iterator[IO[str]]:
    """A text file to write ``path``'s new content into: it replaces ``path`` (atomically,
    on disk) only once the block ends without an error. On an error (a full disk, say), or
    an interrupt, ``path`` is left as it was and no partial file stays behind. A link, a pipe
    or a device (``/dev/stdout``) is written in place instead: replacing it would put a file
    where the link or the device was."""
    if path.exists() and not _regular(path):
        with path.open("w", newline=newline) as f:
            yield f
        return
    fd, temp = _temp_beside(path)
    try:
        with os.fdopen(fd, "w", newline=newline) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        if path.exists():  # keep the permissions it had
            os.chmod(temp, path.stat().st_mode & 0o7777)
        else:
            os.chmod(temp, 0o666 & ~_umask())
        os.replace(temp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
