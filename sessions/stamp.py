"""The version stamp on every stored result: which software made it.

Clinicians (and the brief, after OpenCap) expect to know what produced a result. A stamp reads
``exogait 0.1.0, science 1a2b3c4d5e6f, mujoco 4.0.1, numpy 2.3.4``: the release, a hash of the
science's source (every module of ``models/``: the model, the controller, the cost,
PI^2) and the versions of the libraries whose arithmetic the results depend on. Results with
the same stamp came from the same physics and controller; a change to ``models/`` changes the
stamp even when the release number stays. A job only resumes under its own stamp, and stored
cost landscapes are found only by results of the same stamp.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.resources
from functools import cache

VERSION = importlib.metadata.version("exogait")
"""The release of exogait installed (pyproject.toml's ``version``)."""

STAMP_LENGTH = 128
"""Room for a stamp in the database (characters)."""


@cache
def science_stamp() -> str:
    """The stamp of the results this process makes (computed once: the source is read once)."""
    digest = hashlib.sha256()
    models = importlib.resources.files("exogait.models")
    for item in sorted(models.iterdir(), key=lambda path: path.name):
        if item.name.endswith(".py"):
            digest.update(item.name.encode() + b"\0" + item.read_bytes() + b"\0")
    libraries = ", ".join(
        f"{name} {importlib.metadata.version(name)}" for name in ("mujoco", "numpy")
    )
    stamp = f"exogait {VERSION}, science {digest.hexdigest()[:12]}, {libraries}"
    return stamp[:STAMP_LENGTH]


def made_by(stamp: str | None) -> str:
    """A stored stamp as text; rows made before stamps have none."""
    return stamp or "a version before stamps"
