"""A run's files, staged: written into a hidden directory in ``out_dir`` and moved into place
together once all are written, so that a run that fails (a full disk) or is interrupted leaves
the files of an earlier run as they were, never some of each."""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from exogait.server.reproduce.tables import cell


class StagedOutputs:
    """The files of one run, staged in ``stage`` until ``commit`` (or ``discard``)."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        try:
            self.stage = Path(tempfile.mkdtemp(dir=out_dir, prefix=".reproduce-"))
        except OSError as exc:
            raise ValueError(f"out_dir {out_dir}: cannot write in it: {exc.strerror}") from None

    @contextmanager
    def writing(self, name: str) -> Iterator[Path]:
        """Where to write ``name``; an ``OSError`` meanwhile (a full disk, say) becomes the
        ``ValueError`` naming ``out_dir`` that ``reproduce`` documents (the CLI's ``--out``)."""
        try:
            yield self.stage / name
        except OSError as exc:
            raise ValueError(
                f"out_dir {self.out_dir}: cannot write {name}: {exc.strerror or exc}"
            ) from None

    def write_csv(
        self, name: str, columns: Sequence[str], rows: Sequence[Sequence[object]]
    ) -> None:
        """Write one table: a header of ``columns``, then each row's cells (``cell``)."""
        with self.writing(name) as path, path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            writer.writerows([[cell(x) for x in row] for row in rows])

    def commit(self) -> None:
        """Move every file written into ``out_dir``, each replacing its earlier version."""
        for path in sorted(self.stage.iterdir()):
            with self.writing(path.name):
                os.replace(path, self.out_dir / path.name)
        self.stage.rmdir()

    def discard(self) -> None:
        """Remove the staged files; ``out_dir`` keeps what it had."""
        shutil.rmtree(self.stage, ignore_errors=True)
