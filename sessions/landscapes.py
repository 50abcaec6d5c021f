"""Cost landscapes already walked, kept across restarts (``models.landscape`` walks them,
``landscape_cache`` keeps them in memory too).

A landscape is found by its key, a hash of its spec and of the stamp of the software that
walked it (``exogait.sessions.stamp``): a new version of the science never finds an old landscape. A
landscape holds no patient record (its spec has a body's mass and height, not who it is), so
any signed-in user may find it, as any may walk it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from exogait.sessions import validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Invalid
from exogait.sessions.stamp import science_stamp
from exogait.sessions.tables import Landscape, utcnow


def find_landscape(db: Database, key: str) -> Landscape | None:
    """The landscape stored under ``key``, or None."""
    with db.read() as session:
        return session.scalar(select(Landscape).where(Landscape.key == key))


def save_landscape(
    db: Database,
    key: str,
    spec: Mapping[str, Any],
    cost: Sequence[Sequence[float]],
    m: Sequence[Sequence[int]],
) -> None:
    """Keep a landscape walked by this software under ``key``; one already there stays."""
    if len(key) != 64:
        raise Invalid(f"a landscape key is a 64-character hex digest, got {key!r}")
    cost_rows = [[float(c) for c in row] for row in cost]
    if not all(math.isfinite(c) for row in cost_rows for c in row):
        raise Invalid("a landscape's costs must be finite")
    row = Landscape(
        key=key,
        stamp=science_stamp(),
        spec=validate.json_object("spec", spec),
        cost=cost_rows,
        m=[[int(v) for v in r] for r in m],
        created_at=utcnow(),
    )
    try:
        with db.write() as session:
            session.add(row)
    except IntegrityError:  # the same landscape, saved a moment before by a racing caller
        pass
