"""A check that an output file can be written, made before the work whose results it will hold.

A learning job or a reproduction runs for seconds to minutes; to find only then that its output
cannot be written loses the results. The check opens or creates the file rather than read
permission bits, which do not tell: root passes every permission test, yet cannot create a file
in /proc or on a read-only mount. (A disk that fills up during the work is still found only
when the output is written.)
"""

from __future__ import annotations

import errno
from pathlib import Path


def check_file(path: Path) -> None:
    """Raise ``OSError`` unless the file ``path`` can be written: its directory exists, and the
    file, if there, opens for appending (which leaves it as it was); a new one is created and
    removed again."""
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "it is a directory", str(path))
    if not path.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, "no such directory", str(path.parent))
    if path.exists():
        with path.open("a"):
            return
    with path.open("x"):
        pass
    path.unlink()
