"""``--db`` and ``exogait db``: a database's errors in one line, and which commands may
upgrade its schema (``serve`` and ``db upgrade`` only), on SQLite and on PostgreSQL."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_cli import exogait

from exogait.server.bench.learning import free_port


def test_only_serve_and_db_upgrade_upgrade_a_schema_and_a_newer_one_is_never_touched(
    db_url: str,
) -> None:
    """An admin's `users list` from a newer exogait must not upgrade the database under an
    older server; a database made by a newer exogait is a one-line error, not a traceback."""
    from alembic import command
    from sqlalchemy import inspect
    from sqlalchemy.engine import make_url

    from exogait.sessions import db as dbmod
    from exogait.sessions import schema

    status = exogait("db", "status", "--db", db_url)
    assert status.exit_code == 1 and "no schema yet" in status.stdout
    if make_url(db_url).get_backend_name() == "sqlite":
        assert not Path(str(make_url(db_url).database)).exists()  # asking made no database
    else:
        empty = dbmod.make_engine(db_url)
        assert inspect(empty).get_table_names() == []  # asking made no table
        empty.dispose()
    assert exogait("users", "add", "ana", "--db", db_url).exit_code == 0  # an empty one: created
    head = dbmod.HEAD_REVISION
    status = exogait("db", "status", "--db", db_url)
    assert status.stdout.splitlines()[-1] == f"schema {head}: up to date"
    old = dbmod.REVISIONS[-2]
    engine = dbmod.make_engine(db_url)
    with engine.begin() as connection:
        command.downgrade(schema.alembic_config(connection), old)
    out = exogait("users", "list", "--db", db_url)
    assert out.exit_code == 2 and out.stderr == (
        f"error: --db: the database's schema is at revision {old}, older than this exogait's "
        f"{head}: it needs an upgrade (back the database up first); `exogait db upgrade` does "
        "it\n"
    )
    assert schema.schema_revision(db_url) == old  # untouched
    for refused in (  # a server told not to upgrade (images that update themselves)
        exogait("serve", "--port", str(free_port()), "--no-live", "--no-upgrade", "--db", db_url),
        exogait("serve", "--port", str(free_port()), "--no-live", "--db", db_url,
                env={"EXOGAIT_NO_UPGRADE": "1"}),
    ):  # fmt: skip
        assert refused.exit_code == 2, refused.stderr
        assert f"revision {old}, older than this exogait's" in refused.stderr
        assert schema.schema_revision(db_url) == old
    status = exogait("db", "status", "--db", db_url)
    assert status.exit_code == 1 and f"schema {old}, this exogait's is {head}" in status.stdout
    up = exogait("db", "upgrade", "--db", db_url)
    assert up.exit_code == 0 and up.stdout == f"schema upgraded from {old} to {head}\n"
    assert exogait("users", "list", "--db", db_url).stdout.split()[4:6] == ["1", "ana"]  # kept
    with engine.begin() as connection:
        connection.execute(dbmod.text("UPDATE alembic_version SET version_num = '9999'"))
    engine.dispose()
    for args in (["users", "list"], ["serve", "--port", str(free_port()), "--no-live"],
                 ["db", "upgrade"]):  # fmt: skip
        out = exogait(*args, "--db", db_url)
        assert out.exit_code == 2 and out.stderr == (
            "error: --db: the database's schema is at revision 9999, which this exogait "
            f"(schema {head}) does not know: it was made by a newer exogait; use that one\n"
        ), (args, out.stderr)
    assert exogait("db", "status", "--db", db_url).exit_code == 3  # (2 is an error's)


def test_a_mistyped_database_path_is_an_error_not_a_new_database(tmp_path: Path) -> None:
    missing = tmp_path / "typo" / "x.sqlite3"
    out = exogait("users", "list", "--db", str(missing))
    assert out.exit_code == 2
    assert out.stderr.startswith("error: --db: "), out.stderr
    assert f"directory {missing.parent} " in out.stderr and "does not exist" in out.stderr
    # From the environment, the message names the variable, not an option that was not given.
    out = exogait("users", "list", env={"EXOGAIT_DATABASE_URL": f"sqlite:///{missing}"})
    assert out.exit_code == 2
    assert out.stderr.startswith("error: EXOGAIT_DATABASE_URL: the directory"), out.stderr
    assert not missing.parent.exists()
    # Set but empty (an unset ${VAR} in a compose file) is an error too, not the default.
    out = exogait("users", "list", env={"HOME": str(tmp_path), "EXOGAIT_DATABASE_URL": " "})
    assert out.exit_code == 2
    assert out.stderr.startswith("error: EXOGAIT_DATABASE_URL is set but empty"), out.stderr
    assert not (tmp_path / ".local").exists()
    # The built-in default (the variable unset) is the one path whose directory is created.
    out = exogait("users", "list", env={"EXOGAIT_DATABASE_URL": None, "HOME": str(tmp_path)})
    assert out.exit_code == 0, out.stderr
    assert (tmp_path / ".local/share/exogait/exogait.sqlite3").is_file()


@pytest.mark.parametrize(
    ("url", "says"),
    [
        ("postgresql://postgres@127.0.0.1:5432", "name the database in the URL"),
        ("postgresql://postgres@127.0.0.1:5432/", "name the database in the URL"),
        ("postgresql://postgres@127.0.0.1:notaport/x", "URL: its port is not a number"),
        ("postgresql://postgres@127.0.0.1:0/x", "the port must be in 1-65535, got 0"),
        ("postgresql://postgres@[::1/x", "is not a valid database URL"),
    ],
)
def test_a_bad_postgresql_url_is_a_one_line_error(url: str, says: str) -> None:
    """Without a database name psycopg would quietly use the user's own (``postgres``)."""
    out = exogait("users", "list", "--db", url)
    assert out.exit_code == 2 and out.stderr.startswith("error: --db: database url"), out.stderr
    assert says in out.stderr and len(out.stderr.splitlines()) == 1


def test_a_file_that_is_no_database_is_a_one_line_error(tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("not a database")
    for args in (["users", "list"], ["serve", "--port", str(free_port()), "--no-live"]):
        out = exogait(*args, "--db", str(notes))
        assert out.exit_code == 2, out.stderr
        assert out.stderr == "error: --db: cannot open the database: file is not a database\n"
