"""Database fixtures, and the markers every test is given by what it uses.

Databases: ``db_url`` runs a test on SQLite (a temporary file) and on PostgreSQL, EMPTY (no
tables yet: the migration tests' own); ``migrated_db_url`` likewise, but at the newest schema,
and ``db`` is that one opened. A migrated database is a copy of a template migrated once per
test session (per xdist worker): a file copy for SQLite, and for PostgreSQL a new schema made by
replaying the template's migration statements, a few hundredths of a second where Alembic
takes most of a second. Non-parametrised: ``migrated_sqlite_url``, ``migrated_postgres_url``;
``sqlite_template`` with ``serving.copy_sqlite`` for a fixture of a wider scope.

PostgreSQL: the local server (127.0.0.1:5432, trust auth, database ``test``, user ``postgres``
or ``root``; ``EXOGAIT_TEST_POSTGRES_URL`` overrides). Each test session creates its own
database ``exogait_test_<random>`` (dropped at the end) and each test its own schema in it, so
runs never see each other's rows and may run at the same time. A server that refuses
connections is started once with ``pg_ctlcluster``; if it still cannot be reached the
PostgreSQL tests fail (they never skip: CI has PostgreSQL).

Markers (``pytest_collection_modifyitems``; declared in pyproject.toml): ``postgres`` for a test
parametrised with a database fixture's ``postgresql`` or using a PostgreSQL fixture, ``browser``
for one that uses a fixture (or code) that drives chromium through Playwright, ``slow`` for one
that starts a real ``exogait serve`` (``serving.Server``) in a fixture or in its own body. Other
slow tests carry ``pytest.mark.slow`` themselves. ``make test-fast`` leaves all three out.
"""

from __future__ import annotations

import inspect
import os
import secrets
import subprocess
import time
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

PG_CANDIDATES = (
    "postgresql+psycopg://postgres@127.0.0.1:5432/test",
    "postgresql+psycopg://root@127.0.0.1:5432/test",
)
PG_START = "pg_ctlcluster --skip-systemctl-redirect $(ls /etc/postgresql) main start"
DATABASES = ["sqlite", "postgresql"]
"""The params of ``db_url`` and ``migrated_db_url``."""


# --- markers ------------------------------------------------------------------------------------

PARAMETRISED_DATABASE_FIXTURES = ("db_url", "migrated_db_url")
POSTGRES_FIXTURES = frozenset(
    {
        "postgres_url",
        "own_postgres",
        "postgres_database_url",
        "postgres_template",
        "migrated_postgres_url",
    }
)
BROWSER_FIXTURES = frozenset({"browser", "browsers", "page", "browser_context", "chromium"})
"""Fixtures named so are taken to drive a browser; any other is looked into (``_uses``)."""


def _code_names(code: types.CodeType) -> set[str]:
    """The global and attribute names ``code`` and the functions defined in it refer to."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return names


def _uses(func: Callable[..., Any], wanted: Callable[[object], bool]) -> bool:
    """Whether ``func``'s code refers to a module-level object that is ``wanted``, or to an
    attribute of a module it imports (``serving.Server``) that is."""
    func = inspect.unwrap(func)
    code = getattr(func, "__code__", None)
    if code is None:
        return False
    names = _code_names(code)
    known = getattr(func, "__globals__", {})
    seen = [known[name] for name in names if name in known]
    for module in [obj for obj in seen if isinstance(obj, types.ModuleType)]:
        seen += [vars(module)[name] for name in names if name in vars(module)]  # never imports
    return any(wanted(obj) for obj in seen)


def _is_playwright(obj: object) -> bool:
    module = obj.__name__ if isinstance(obj, types.ModuleType) else getattr(obj, "__module__", "")
    return isinstance(module, str) and module.split(".")[0] == "playwright"


def _is_real_server(obj: object) -> bool:
    """``serving.Server`` (``exogait serve`` as a process), or a subclass of it."""
    from serving import Server

    return isinstance(obj, type) and issubclass(obj, Server)


def _fixture_defs(item: pytest.Item) -> list[Any]:
    """Every fixture the test uses (``FixtureDef``), those its fixtures use included."""
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.values() if info is not None else ()
    return [fixturedef for same_name in defs for fixturedef in same_name]


def _on_postgresql(item: pytest.Item, fixtures: list[Any]) -> bool:
    """Whether the test runs with a fixture's ``postgresql`` param: ``db_url``'s, or that of
    any fixture parametrised over ``DATABASES``'s names."""
    params = getattr(getattr(item, "callspec", None), "params", {})
    if any(params.get(name) == "postgresql" for name in PARAMETRISED_DATABASE_FIXTURES):
        return True
    return any(
        isinstance(f.params, list | tuple)
        and "postgresql" in f.params
        and params.get(f.argname) == "postgresql"
        and not (getattr(f.func, "__module__", None) or "").startswith("_pytest.")  # parametrize
        for f in fixtures
    )


def _markers_for(item: pytest.Item) -> set[str]:
    names = set(getattr(item, "fixturenames", ()))
    fixtures = _fixture_defs(item)
    wanted = set()
    if names & POSTGRES_FIXTURES or _on_postgresql(item, fixtures):
        wanted.add("postgres")
    test = getattr(item, "function", None)
    bodies = [f.func for f in fixtures] + ([test] if test is not None else [])
    if names & BROWSER_FIXTURES or any(_uses(func, _is_playwright) for func in bodies):
        wanted.add("browser")
    if any(_uses(func, _is_real_server) for func in bodies):
        wanted.add("slow")
    return wanted


LONGEST_FIRST = ("test_web.py", "test_learning.py", "test_reproduce.py", "test_serve_process.py")
"""The modules of the longest runs, in that order, before the rest: on xdist processes the
browser tests, which mostly wait, then run beside the physics instead of after it, and no
process is left alone with a long module at the end."""
SHARED_GROUPS = {"test_reproduce_claims.py": "test_reproduce.py"}
"""Modules that read another's once-per-process result (the quick reproduction run): on the
same xdist process as it, or that run is made twice."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        for name in sorted(_markers_for(item) - {m.name for m in item.iter_markers()}):
            item.add_marker(name)
        # A module to an xdist process (``--dist loadgroup``): its module fixtures made once.
        group = SHARED_GROUPS.get(item.path.name, item.path.name)
        item.add_marker(pytest.mark.xdist_group(f"{item.path.parent.name}/{group}"))
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(
        key=lambda item: rank.get(SHARED_GROUPS.get(item.path.name, item.path.name), len(rank))
    )


# --- PostgreSQL ---------------------------------------------------------------------------------


def _try_connect(urls: tuple[str, ...]) -> tuple[Any | None, list[str]]:
    """The first URL that answers ``SELECT 1``, and the errors of the others."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.pool import NullPool

    errors = []
    for url in urls:
        engine = create_engine(url, poolclass=NullPool, connect_args={"connect_timeout": 3})
        try:
            with engine.connect() as connection:
                connection.execute(text("SELECT 1"))
            return engine.url, errors
        except Exception as exc:  # any failure means: try the next URL
            errors.append(f"{url}: {str(exc).splitlines()[0]}")
        finally:
            engine.dispose()
    return None, errors


def _postgres_admin_url() -> Any:
    override = os.environ.get("EXOGAIT_TEST_POSTGRES_URL", "").strip()
    urls = (override,) if override else PG_CANDIDATES
    url, errors = _try_connect(urls)
    if url is not None:
        return url
    started = subprocess.run(PG_START, shell=True, capture_output=True, text=True, timeout=60)
    for _ in range(20):
        url, errors = _try_connect(urls)
        if url is not None:
            return url
        time.sleep(0.5)
    pytest.fail(
        "PostgreSQL is unreachable, and these tests need it (CI has it): tried "
        + "; ".join(errors)
        + f". Starting it with `{PG_START}` answered {started.returncode}: "
        + (started.stderr or started.stdout).strip(),
        pytrace=False,
    )


@dataclass
class FreshPostgres:
    """A PostgreSQL database of a test's own, and the outages a test can cause on it."""

    url: Any  # sqlalchemy URL
    name: str
    admin: Any  # an AUTOCOMMIT engine on the server's admin database

    def _run(self, *statements: str) -> None:
        with self.admin.connect() as connection:
            for statement in statements:
                connection.exec_driver_sql(statement)

    def drop(self) -> None:
        """Drop the database under whoever is connected: an outage for good."""
        self._run(f'DROP DATABASE IF EXISTS "{self.name}" WITH (FORCE)')

    def recreate(self) -> None:
        """Make the dropped database again, empty (no schema): a wrong restore."""
        self._run(f'CREATE DATABASE "{self.name}"')

    def block(self) -> None:
        """Refuse new connections and end those open: an outage until ``unblock``."""
        self._run(
            f'ALTER DATABASE "{self.name}" ALLOW_CONNECTIONS false',
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
            f"WHERE datname = '{self.name}' AND pid <> pg_backend_pid()",
        )

    def unblock(self) -> None:
        self._run(f'ALTER DATABASE "{self.name}" ALLOW_CONNECTIONS true')


@contextmanager
def _fresh_postgres_database(prefix: str) -> Iterator[FreshPostgres]:
    """A new PostgreSQL database ``<prefix>_<random>``, dropped when the block ends without
    an error."""
    from sqlalchemy import create_engine

    admin_url = _postgres_admin_url()
    name = f"{prefix}_{secrets.token_hex(6)}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    try:
        fresh = FreshPostgres(admin_url.set(database=name), name, admin)
        fresh._run(f'CREATE DATABASE "{name}"')
        yield fresh
        fresh.drop()
    finally:
        admin.dispose()


@pytest.fixture(scope="session")
def postgres_database_url() -> Iterator[Any]:
    """A fresh PostgreSQL database for this test session, dropped at its end."""
    with _fresh_postgres_database("exogait_test") as fresh:
        yield fresh.url


@pytest.fixture
def own_postgres() -> Iterator[FreshPostgres]:
    """A PostgreSQL database of this test's own, to cause outages on (``drop``, ``block``);
    dropped at the end in any case."""
    with _fresh_postgres_database("exogait_own") as fresh:
        yield fresh


def _new_schema(database_url: Any, statements: tuple[tuple[str, Any], ...] = ()) -> str:
    """A URL whose ``search_path`` is a new schema in ``database_url``'s database, in which
    ``statements`` (``(sql, parameters)``, as the driver was given them) were run, in one
    transaction. The schema goes when the session's database is dropped."""
    from sqlalchemy import create_engine
    from sqlalchemy.pool import NullPool

    schema = f"t_{secrets.token_hex(6)}"
    engine = create_engine(database_url, poolclass=NullPool)
    try:
        with engine.begin() as connection:
            connection.exec_driver_sql(f'CREATE SCHEMA "{schema}"')
            connection.exec_driver_sql(f'SET LOCAL search_path TO "{schema}"')
            cursor = connection.connection.driver_connection.cursor()
            for statement, parameters in statements:
                cursor.execute(statement, parameters)
    finally:
        engine.dispose()
    url = database_url.update_query_dict({"options": f"-csearch_path={schema}"})
    return url.render_as_string(hide_password=False)


@pytest.fixture
def postgres_url(postgres_database_url: Any) -> str:
    """A URL whose ``search_path`` is a fresh, empty schema in the session's database."""
    return _new_schema(postgres_database_url)


@pytest.fixture(scope="session")
def postgres_template(postgres_database_url: Any) -> tuple[tuple[str, Any], ...]:
    """The statements that migrate an empty PostgreSQL schema to head, as ``migrate`` ran
    them on this session's template schema (its reads left out: a copy needs none)."""
    from sqlalchemy import event
    from sqlalchemy.engine import Engine, make_url

    from exogait.sessions import migrate

    template = make_url(_new_schema(postgres_database_url))
    recorded: list[tuple[str, Any]] = []

    def record(
        connection: Any, _cursor: Any, statement: str, parameters: Any, context: Any, _many: bool
    ) -> None:
        if connection.engine.url.query.get("options") != template.query["options"]:
            return  # another engine's
        if statement.lstrip()[:6].upper() in ("SELECT", "SHOW"):
            return  # a read (the revision, the tables there): a copy needs none
        # As the driver was given it: without parameters, "%" is not an escape.
        no_parameters = not parameters and getattr(context, "no_parameters", False)
        recorded.append((statement, None if no_parameters else parameters))

    event.listen(Engine, "before_cursor_execute", record)
    try:
        migrate(template.render_as_string(hide_password=False))
    finally:
        event.remove(Engine, "before_cursor_execute", record)
    assert any(s.lstrip().upper().startswith("CREATE TABLE") for s, _ in recorded), recorded
    schema = template.query["options"].removeprefix("-csearch_path=")
    assert not [s for s, _ in recorded if schema in s], "a statement names the template's schema"
    return tuple(recorded)


@pytest.fixture
def migrated_postgres_url(postgres_database_url: Any, postgres_template: tuple) -> str:
    """A URL whose ``search_path`` is a fresh schema at head (the session's template's)."""
    return _new_schema(postgres_database_url, postgres_template)


# --- SQLite, and either ---------------------------------------------------------------------------


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A SQLite file migrated to head once per session, all of it in the one file (no -wal)
    so that a copy is the whole database: copy it with ``serving.copy_sqlite``."""
    import sqlite3
    from contextlib import closing

    from exogait.sessions import open_database

    path = tmp_path_factory.mktemp("template") / "template.sqlite3"
    open_database(f"sqlite:///{path}").close()
    with closing(sqlite3.connect(path)) as connection:
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    for suffix in ("-wal", "-shm"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)
    return path


@pytest.fixture
def migrated_sqlite_url(sqlite_template: Path, tmp_path: Path) -> str:
    """A SQLite file at head of this test's own (a copy of the session's template)."""
    from serving import copy_sqlite

    return copy_sqlite(sqlite_template, tmp_path / "migrated.sqlite3")


@pytest.fixture(params=DATABASES)
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """An empty database (no tables yet): a SQLite file, or a fresh PostgreSQL schema."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'exogait.sqlite3'}"
    return request.getfixturevalue("postgres_url")


@pytest.fixture(params=DATABASES)
def migrated_db_url(request: pytest.FixtureRequest) -> str:
    """A database at the newest schema, no rows: a SQLite file, or a PostgreSQL schema."""
    if request.param == "sqlite":
        return request.getfixturevalue("migrated_sqlite_url")
    return request.getfixturevalue("migrated_postgres_url")


@pytest.fixture
def db(migrated_db_url: str) -> Iterator[Any]:
    """``migrated_db_url`` opened as an ``exogait.sessions.Database``."""
    from exogait.sessions import Database

    database = Database(migrated_db_url)  # at head already (what open_database would check)
    try:
        yield database
    finally:
        database.close()
