"""exogait.sessions against SQLite and PostgreSQL (the ``db_url`` / ``db`` fixtures)."""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from dataclasses import asdict
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import event, inspect, text
from sqlalchemy import update as sa_update
from sqlalchemy.engine import make_url
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.orm.exc import DetachedInstanceError

from exogait.models.cost import CostWeights
from exogait.models.episode import EpisodeSpec
from exogait.models.learning import EpisodeSummary, Learner, LearnSpec, UpdateRecord
from exogait.models.patient import Patient as Body
from exogait.sessions import (
    Conflict,
    Database,
    Forbidden,
    Invalid,
    NotFound,
    audit,
    episodes,
    jobs,
    landscapes,
    migrate,
    patients,
    profiles,
    resolve_url,
    schema,
    signins,
    users,
)
from exogait.sessions import db as dbmod
from exogait.sessions.lease import PG_SERVER_KEEPALIVES, ServerLease
from exogait.sessions.stamp import VERSION, science_stamp
from exogait.sessions.tables import Base, Job, SignIn

TABLES = {"users", "patients", "profiles", "jobs", "episodes", "landscapes", "audit_log", "signins"}
GAIT = {"n_steps": 6, "cost_form": "normalised"}


def three_users(db: Database):
    alice, _ = users.create_user(db, "alice", "clinician")
    bob, _ = users.create_user(db, "bob", "clinician")
    root, _ = users.create_user(db, "root", "admin")
    return alice, bob, root


def new_patient(db: Database, owner, code: str = "P-001", **fields):
    values = {"mass_kg": 72.0, "height_m": 1.76, "notes": "left hemiparesis", **fields}
    return patients.create_patient(db, owner, code=code, **values)


def new_version(db: Database, actor, patient_id: int, k: float, **kw):
    return profiles.create_version(
        db,
        actor,
        patient_id,
        k=k,
        t=0.13,
        slope_deg=12.0,
        weights=(0.5, 0.25, 0.25),
        gait=GAIT,
        **kw,
    )


def update_record(index: int) -> UpdateRecord:
    summary = EpisodeSummary(
        k=1.53 + index / 10,
        t=0.13,
        cost=0.1 + 0.2,  # not exactly representable: checks the exact float round trip
        m=6,
        crutch_load_n=None,
        pitch_variance_deg2=3.25,
        step_length_m=0.147,
        fall=None,
        step_costs=(0.05, 0.25),
    )
    return UpdateRecord(index, (1.53, 0.13), summary, (summary, summary), (1.5, 0.12), (0.25, 0.09))


def checkpoint_after(records: list[UpdateRecord]) -> dict:
    state = Learner(LearnSpec()).state_dict()
    return {**state, "history": [r.to_dict() for r in records]}


def as_json(value):
    """``value`` after a JSON round trip (tuples become lists), as the database returns it."""
    return json.loads(json.dumps(value))


# --- the database itself ------------------------------------------------------------------------


def test_migrations_create_all_tables_and_are_idempotent(db_url: str) -> None:
    engine = dbmod.make_engine(db_url)
    try:
        assert set(inspect(engine).get_table_names()) == set()
        assert schema.current_revision(db_url) is None
        migrate(db_url)
        assert set(inspect(engine).get_table_names()) == TABLES | {"alembic_version"}
        assert schema.current_revision(db_url) == schema.head_revision() == dbmod.HEAD_REVISION
        history = ScriptDirectory.from_config(schema.alembic_config()).walk_revisions()
        assert tuple(reversed([r.revision for r in history])) == dbmod.REVISIONS
        migrate(db_url)  # a second start migrates nothing and breaks nothing
        assert schema.current_revision(db_url) == schema.head_revision()
        with engine.connect() as connection:
            assert connection.execute(text("SELECT count(*) FROM alembic_version")).scalar() == 1
            # the hand-written migration builds exactly the schema of the ORM tables
            assert compare_metadata(MigrationContext.configure(connection), Base.metadata) == []
    finally:
        engine.dispose()


def _schema_of(url: str) -> dict:
    """What a database holds, as compared below: every table's columns, keys, indexes and
    constraints, and its rows' count (the revision's, for alembic_version)."""
    engine = dbmod.make_engine(url)
    try:
        with engine.connect() as connection:
            look = inspect(connection)
            held = {}
            for table in sorted(look.get_table_names()):
                columns = [
                    (c["name"], str(c["type"]), c["nullable"], str(c.get("default")))
                    for c in look.get_columns(table)
                ]
                held[table] = {
                    "columns": columns,
                    "primary key": look.get_pk_constraint(table)["constrained_columns"],
                    "foreign keys": sorted(
                        (fk["constrained_columns"], fk["referred_table"], fk["referred_columns"])
                        for fk in look.get_foreign_keys(table)
                    ),
                    "indexes": sorted(
                        (ix["name"], ix["column_names"], ix["unique"])
                        for ix in look.get_indexes(table)
                    ),
                    "unique": sorted(
                        (uc["name"], uc["column_names"])
                        for uc in look.get_unique_constraints(table)
                    ),
                    "checks": sorted(
                        (ck["name"], ck["sqltext"]) for ck in look.get_check_constraints(table)
                    ),
                    "rows": connection.scalar(text(f"SELECT count(*) FROM {table}")),
                }
            held["revision"] = dbmod.read_revision(connection)
            return held
    finally:
        engine.dispose()


def test_the_migrated_template_is_what_migrate_gives_an_empty_database(
    migrated_db_url: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    """conftest's ``migrated_db_url`` (and so ``db``) copies one database migrated per test
    session: a file copy for SQLite, the migration's statements replayed into a new schema for
    PostgreSQL. The copy must be what ``migrate`` makes of an empty database, and its own."""
    if make_url(migrated_db_url).get_backend_name() == "sqlite":
        fresh = f"sqlite:///{tmp_path / 'fresh.sqlite3'}"
        path = Path(make_url(migrated_db_url).database)
        assert stat.S_IMODE(path.stat().st_mode) == 0o600  # as open_database makes one
        assert not Path(f"{path}-wal").exists()  # the whole database is in the file copied
    else:
        fresh = request.getfixturevalue("postgres_url")
    migrate(fresh)
    copied = _schema_of(migrated_db_url)
    assert copied == _schema_of(fresh)
    assert set(copied) == TABLES | {"alembic_version", "revision"}
    assert copied["revision"] == dbmod.HEAD_REVISION
    with schema.open_database(migrated_db_url) as db:  # nothing to migrate; a working database
        with db.engine.connect() as connection:
            assert compare_metadata(MigrationContext.configure(connection), Base.metadata) == []
            if db.dialect == "sqlite":
                assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        alice, _ = users.create_user(db, "alice", "clinician")
        assert alice.id == 1 and new_patient(db, alice).id == 1  # its own sequences, from 1


def test_a_database_of_the_first_revision_upgrades_keeping_its_rows(db_url: str) -> None:
    """Rows made before stamps keep none (NULL), profiles of eq. (7)'s days w4 = 0; the
    downgrade goes back to 0001 cleanly."""
    from alembic import command

    engine = dbmod.make_engine(db_url)

    def to(revision: str, how=command.upgrade) -> None:
        with engine.begin() as connection:
            how(schema.alembic_config(connection), revision)

    try:
        to("0001")
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO users (id, name, role, token_hash, created_at) "
                    "VALUES (1, 'old', 'clinician', :hash, CURRENT_TIMESTAMP)"
                ),
                {"hash": "0" * 64},
            )
            connection.execute(
                text(
                    "INSERT INTO episodes (id, owner_id, spec, metrics, created_at) "
                    "VALUES (7, 1, '{}', '{}', CURRENT_TIMESTAMP)"
                )
            )
            connection.execute(
                text(
                    "INSERT INTO patients (id, owner_id, code, mass_kg, height_m, notes, "
                    "created_at) VALUES (3, 1, 'P', 70, 1.7, '', CURRENT_TIMESTAMP)"
                )
            )
            connection.execute(
                text(
                    "INSERT INTO profiles (id, patient_id, version, k, t, slope_deg, w1, w2, w3, "
                    "gait, created_by, created_at, is_active) VALUES (5, 3, 1, 1.5, 0.1, 12, "
                    "0.5, 0.25, 0.25, '{}', 1, CURRENT_TIMESTAMP, true)"
                )
            )
        migrate(db_url)
        assert schema.current_revision(db_url) == dbmod.HEAD_REVISION
        with engine.connect() as connection:
            assert connection.execute(text("SELECT id, stamp FROM episodes")).all() == [(7, None)]
            weights = connection.execute(text("SELECT w1, w2, w3, w4 FROM profiles")).all()
            assert weights == [(0.5, 0.25, 0.25, 0.0)]
        to("0001", command.downgrade)
        assert "landscapes" not in inspect(engine).get_table_names()
        assert "stamp" not in {c["name"] for c in inspect(engine).get_columns("episodes")}
        assert "w4" not in {c["name"] for c in inspect(engine).get_columns("profiles")}
        with engine.connect() as connection:
            assert connection.execute(text("SELECT id FROM episodes")).all() == [(7,)]
    finally:
        engine.dispose()


@pytest.mark.slow  # a second Python process, exogait imported: seconds
def test_servers_starting_together_migrate_once(db_url: str) -> None:
    code = "import sys; from exogait.sessions import migrate; migrate(sys.argv[1])"
    other = subprocess.Popen(
        [sys.executable, "-c", code, db_url], stderr=subprocess.PIPE, text=True
    )
    time.sleep(0.4)  # let it get going (its imports take most of a second)
    migrate(db_url)  # this process starts at about the same time
    _, stderr = other.communicate(timeout=60)
    assert other.returncode == 0, stderr
    assert schema.current_revision(db_url) == schema.head_revision()


def test_the_schema_is_never_mixed_into_another_applications_database(db_url: str) -> None:
    """The maintenance database ``postgres``, or one another application uses, named by
    mistake: refused, and left as it was."""
    from sqlalchemy import create_engine

    engine = create_engine(db_url)
    try:
        with engine.begin() as connection:
            connection.execute(text("CREATE TABLE other_app (id integer PRIMARY KEY)"))
        for look in (schema.open_database, schema.schema_revision):  # (db status asks this)
            with pytest.raises(Invalid, match=r"holds tables that are not exogait's \(other_app"):
                look(db_url)
        with engine.connect() as connection:
            assert inspect(connection).get_table_names() == ["other_app"]
    finally:
        engine.dispose()


def test_resolve_url(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv(dbmod.ENV_VAR, raising=False)
    default = tmp_path / ".local/share/exogait/exogait.sqlite3"
    assert resolve_url(None) == f"sqlite:///{default}"
    assert default.parent.is_dir()
    monkeypatch.setenv(dbmod.ENV_VAR, "postgres://u@127.0.0.1:5432/clinic")
    assert resolve_url(None) == "postgresql+psycopg://u@127.0.0.1:5432/clinic"
    (tmp_path / "other").mkdir()
    explicit = tmp_path / "other/x.sqlite3"
    assert resolve_url(str(explicit)) == f"sqlite:///{explicit}"  # the argument wins
    # A SQLite file given by hand needs its directory: a typo must not make a fresh database.
    missing = tmp_path / "typo/x.sqlite3"
    for given in (str(missing), f"sqlite:///{missing}"):
        with pytest.raises(Invalid, match=f"directory {tmp_path / 'typo'} .* does not exist"):
            resolve_url(given)
    monkeypatch.setenv(dbmod.ENV_VAR, str(missing))
    with pytest.raises(Invalid, match=f"{dbmod.ENV_VAR}: the directory"):
        resolve_url(None)
    assert not (tmp_path / "typo").exists()
    url = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
    assert resolve_url(url) == url
    # Set but empty (an unset ${VAR} in a compose file): never the default file instead.
    for empty in ("", "  "):
        monkeypatch.setenv(dbmod.ENV_VAR, empty)
        with pytest.raises(Invalid, match=f"{dbmod.ENV_VAR} is set but empty: give a database"):
            resolve_url(None)
    for bad, words in [
        ("mysql://u@h/db", "only sqlite and postgresql"),
        ("sqlite://", "in-memory"),
        ("sqlite:///:memory:", "in-memory"),
        ("postgresql+psycopg2://u@h/db", "psycopg 3"),
        ("", "non-empty"),
    ]:
        with pytest.raises(Invalid, match=words):
            resolve_url(bad)


def test_a_new_sqlite_database_is_its_owners_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Patients' data: not readable by the machine's other users, whatever the umask."""
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv(dbmod.ENV_VAR, raising=False)
    old_umask = os.umask(0o022)
    try:
        with schema.open_database(None) as db:
            users.create_user(db, "alice", "clinician")
            default = Path(make_url(db.url).database)
            files = [default, Path(f"{default}-wal"), Path(f"{default}-shm")]
            assert all(f.exists() for f in files)
            assert {f.name: stat.S_IMODE(f.stat().st_mode) for f in files} == {
                f.name: 0o600 for f in files
            }
        assert stat.S_IMODE(default.parent.stat().st_mode) == 0o700
        # A file given by hand too; an existing file keeps its mode (the owner chose it).
        given = tmp_path / "given.sqlite3"
        schema.open_database(str(given)).close()
        assert stat.S_IMODE(given.stat().st_mode) == 0o600
        kept = tmp_path / "kept.sqlite3"
        kept.touch(mode=0o640)
        kept.chmod(0o640)
        schema.open_database(str(kept)).close()
        assert stat.S_IMODE(kept.stat().st_mode) == 0o640
    finally:
        os.umask(old_umask)


def test_a_sqlite_file_that_cannot_be_made_is_a_one_line_error() -> None:
    with pytest.raises(Invalid, match="cannot create the SQLite file /proc/x.sqlite3: "):
        schema.open_database("/proc/x.sqlite3")  # a directory where no file can be made


def test_a_urls_own_connection_options_win_over_the_defaults() -> None:
    url = make_url("postgresql+psycopg://u@127.0.0.1:5432/db?connect_timeout=30")
    given = dbmod.pg_connect_args(url)
    assert "connect_timeout" not in given  # the URL's 30 s, not our 10
    assert given == {k: v for k, v in dbmod.PG_CONNECT_ARGS.items() if k != "connect_timeout"}
    assert dbmod.pg_connect_args(make_url("postgresql+psycopg://u@h/db")) == dbmod.PG_CONNECT_ARGS


def test_a_postgresql_database_that_never_answers_fails_in_seconds(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A port that takes the connection and then says nothing (a hung database, a stuck
    proxy): the attempt gives up after libpq's connect_timeout, where it would hang."""
    monkeypatch.setitem(dbmod.PG_CONNECT_ARGS, "connect_timeout", 2)
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        url = f"postgresql://postgres@127.0.0.1:{silent.getsockname()[1]}/test"
        outcome: list[BaseException | None] = []

        def connect() -> None:
            try:
                with dbmod.make_engine(url).connect():
                    outcome.append(None)
            except BaseException as exc:  # noqa: BLE001 - the test reads it
                outcome.append(exc)

        attempt = threading.Thread(target=connect, daemon=True)
        attempt.start()
        attempt.join(timeout=30)
        assert outcome, "the connection attempt still hangs after 30 s"
        assert isinstance(outcome[0], OperationalError), outcome[0]


def test_sqlite_runs_in_wal_mode_with_foreign_keys(tmp_path: Path) -> None:
    with schema.open_database(str(tmp_path / "x.sqlite3")) as db:
        with db.engine.connect() as connection:
            assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
            assert connection.exec_driver_sql("PRAGMA busy_timeout").scalar() == 30000
        with pytest.raises(IntegrityError), db.write() as session:
            session.execute(
                text(
                    "INSERT INTO patients (owner_id, code, mass_kg, height_m, notes, created_at)"
                    " VALUES (999, 'X', 70, 1.7, '', '2025-01-01 00:00:00')"
                )
            )


def test_timestamps_are_utc(db: Database) -> None:
    before = datetime.now(UTC)
    alice, _ = users.create_user(db, "alice", "clinician")
    patient = new_patient(db, alice)
    stored = patients.get_patient(db, alice, patient.id)
    assert stored is not None
    for value in (alice.created_at, stored.created_at, users.get_user(db, alice.id).created_at):
        assert value.tzinfo is not None and value.utcoffset() == timedelta(0)
        assert before - timedelta(seconds=1) <= value <= datetime.now(UTC)
    assert stored.created_at == patient.created_at


# --- users and tokens ---------------------------------------------------------------------------


def test_tokens_are_stored_only_as_hashes(db: Database) -> None:
    alice, token = users.create_user(db, "alice", "clinician")
    root, root_token = users.create_user(db, "root", "admin")
    assert len(token) >= 43 and token != root_token
    with db.engine.connect() as connection:
        rows = connection.execute(text("SELECT * FROM users")).all()
    dump = repr(rows)
    assert token not in dump and root_token not in dump
    assert alice.token_hash == hashlib.sha256(token.encode()).hexdigest()
    assert alice.token_hash in dump

    assert users.authenticate(db, token).name == "alice"
    assert users.authenticate(db, root_token).role == "admin"
    for wrong in (token[:-1], token + "x", "", None, alice.token_hash, "x" * 10_000):
        assert users.authenticate(db, wrong) is None

    revoked = users.revoke_token(db, "alice")
    assert revoked.revoked_at is not None
    assert users.authenticate(db, token) is None
    assert users.authenticate(db, root_token) is not None  # only alice's token
    with pytest.raises(Forbidden, match="revoked"):
        new_patient(db, revoked)

    _, fresh = users.rotate_token(db, "alice")
    assert users.authenticate(db, fresh).name == "alice"
    assert users.authenticate(db, token) is None
    _, newer = users.rotate_token(db, "root")
    assert users.authenticate(db, root_token) is None and users.authenticate(db, newer)
    with pytest.raises(NotFound, match="nobody"):
        users.revoke_token(db, "nobody")
    assert [u.name for u in users.list_users(db)] == ["alice", "root"]
    # Every account change is audited, made by the `users` command (no acting user), and the
    # log never holds a token or its hash.
    logged = audit.list_entries(db, entity="user")
    assert [(e.action, e.entity_id, e.actor_id) for e in logged] == [
        ("create", alice.id, None), ("create", root.id, None), ("revoke", alice.id, None),
        ("token", alice.id, None), ("token", root.id, None),
    ]  # fmt: skip
    assert logged[2].old["revoked_at"] is None and logged[2].new["revoked_at"] is not None
    assert logged[3].old["revoked_at"] is not None and logged[3].new["revoked_at"] is None
    assert users.revoke_token(db, "alice") and users.revoke_token(db, "alice")  # once logged
    assert [e.action for e in audit.list_entries(db, entity="user")].count("revoke") == 2
    dump = repr([(e.old, e.new) for e in audit.list_entries(db, entity="user")])
    for secret in (token, root_token, fresh, newer, alice.token_hash):
        assert secret not in dump


def test_a_live_sign_in_ends_by_sign_out_expiry_revocation_or_rotation(db: Database) -> None:
    alice, token = users.create_user(db, "alice", "clinician")
    secret = signins.sign_in(db, alice)
    assert secret != token and users.authenticate(db, secret) is None  # no REST access
    with db.engine.connect() as connection:
        assert secret not in repr(connection.execute(text("SELECT * FROM signins")).all())
    signed = signins.signed_in(db, secret)
    assert signed is not None and signed.user.name == "alice"
    assert signins.still_valid(db, signed.signin_id)
    for wrong in (secret[:-1], "", None, token, "x" * 10_000):
        assert signins.signed_in(db, wrong) is None
    # Signed out: the same cookie, wherever it was copied, opens nothing.
    other = signins.sign_in(db, alice)
    signins.sign_out(db, secret)
    assert signins.signed_in(db, secret) is None and not signins.still_valid(db, signed.signin_id)
    assert signins.signed_in(db, other) is not None  # another browser's sign-in stays
    # Expired: 12 hours after signing in, the server refuses it whatever the browser keeps.
    with db.write() as session:
        session.execute(sa_update(SignIn).values(expires_at=datetime.now(UTC) - timedelta(1)))
    assert signins.signed_in(db, other) is None
    # The token revoked, or replaced: its sign-ins end; a new token signs in anew.
    third = signins.sign_in(db, alice)
    users.revoke_token(db, "alice")
    assert signins.signed_in(db, third) is None
    fresh_user, _ = users.rotate_token(db, "alice")
    assert signins.signed_in(db, third) is None  # made with the old token: not back
    assert signins.signed_in(db, signins.sign_in(db, fresh_user)) is not None
    signins.sign_out(db, "no such secret")  # nothing to end: no error
    # Rows are kept 90 days past their expiry (who signed in when), then go.
    with db.write() as session:
        session.execute(sa_update(SignIn).values(expires_at=datetime.now(UTC) - timedelta(91)))
    signins.sign_in(db, fresh_user)
    with db.read() as session:
        assert session.query(SignIn).count() == 1


# --- patients -----------------------------------------------------------------------------------


def test_clinicians_see_only_their_patients(db: Database) -> None:
    alice, bob, root = three_users(db)
    mine = new_patient(db, alice, "A-1")
    theirs = new_patient(db, bob, "B-1")
    new_patient(db, bob, "A-1")  # codes are unique per clinician only

    assert [p.code for p in patients.list_patients(db, alice)] == ["A-1"]
    assert [p.id for p in patients.list_patients(db, bob)] == [theirs.id, theirs.id + 1]
    assert len(patients.list_patients(db, root)) == 3
    assert [p.id for p in patients.list_patients(db, root, limit=2)] == [mine.id, theirs.id]
    assert [p.id for p in patients.list_patients(db, root, after_id=theirs.id)] == [theirs.id + 1]
    assert patients.list_patients(db, bob, after_id=theirs.id, limit=1)[0].id == theirs.id + 1
    for bad in ({"limit": 0}, {"limit": 1001}, {"after_id": -1}):
        with pytest.raises(Invalid, match=f"^{next(iter(bad))} must be"):
            patients.list_patients(db, root, **bad)
    assert patients.get_patient(db, bob, mine.id) is None
    assert patients.get_patient(db, alice, mine.id).code == "A-1"
    assert patients.get_patient(db, root, mine.id).owner_id == alice.id
    assert patients.get_patient(db, alice, 10_000) is None

    with pytest.raises(NotFound):
        patients.update_patient(db, bob, mine.id, notes="mine now")
    with pytest.raises(NotFound):
        patients.delete_patient(db, bob, mine.id)
    with pytest.raises(NotFound):
        new_version(db, bob, mine.id, 1.5)
    with pytest.raises(NotFound):
        profiles.list_versions(db, bob, mine.id)
    with pytest.raises(NotFound):
        jobs.create_job(db, bob, LearnSpec(), patient_id=mine.id)
    assert patients.get_patient(db, alice, mine.id).notes == "left hemiparesis"

    # an admin may act on any patient and create one for a clinician; a clinician may not
    patients.update_patient(db, root, mine.id, notes="checked by admin")
    assert patients.get_patient(db, alice, mine.id).notes == "checked by admin"
    made = new_patient(db, root, "A-2", owner_id=alice.id)
    assert made.owner_id == alice.id and patients.get_patient(db, alice, made.id)
    with pytest.raises(Conflict, match="'a-2' is already used by clinician 'alice' "):
        new_patient(db, root, "a-2", owner_id=alice.id)  # her code, not the admin's
    with pytest.raises(Forbidden):
        new_patient(db, bob, "B-9", owner_id=alice.id)


def test_soft_delete_hides_the_patient_but_keeps_the_row(db: Database) -> None:
    alice, _, root = three_users(db)
    patient = new_patient(db, alice)
    new_version(db, alice, patient.id, 1.5)
    deleted = patients.delete_patient(db, alice, patient.id)
    assert deleted.deleted_at is not None

    assert patients.list_patients(db, alice) == []
    assert patients.list_patients(db, root) == []
    assert patients.get_patient(db, alice, patient.id) is None
    assert [p.id for p in patients.list_patients(db, alice, include_deleted=True)] == [patient.id]
    assert patients.get_patient(db, alice, patient.id, include_deleted=True).code == "P-001"
    with db.engine.connect() as connection:
        row = connection.execute(
            text("SELECT code, deleted_at FROM patients WHERE id = :id"), {"id": patient.id}
        ).one()
    assert row.code == "P-001" and row.deleted_at is not None
    # its profile versions stay readable when asked for
    assert len(profiles.list_versions(db, alice, patient.id, include_deleted=True)) == 1

    for change in (
        lambda: patients.delete_patient(db, alice, patient.id),
        lambda: patients.update_patient(db, alice, patient.id, mass_kg=80.0),
        lambda: new_version(db, alice, patient.id, 1.6),
    ):
        with pytest.raises(NotFound, match="deleted"):
            change()


def test_a_deleted_patient_can_be_restored_by_who_may_see_it(db: Database) -> None:
    alice, bob, root = three_users(db)
    patient = new_patient(db, alice)
    new_version(db, alice, patient.id, 1.5)
    with pytest.raises(Conflict, match=f"patient {patient.id} is not deleted"):
        patients.restore_patient(db, alice, patient.id)
    patients.delete_patient(db, alice, patient.id)
    with pytest.raises(NotFound):
        patients.restore_patient(db, bob, patient.id)  # not bob's: as if it did not exist
    restored = patients.restore_patient(db, root, patient.id)
    assert restored.deleted_at is None
    assert [p.id for p in patients.list_patients(db, alice)] == [patient.id]
    assert len(profiles.list_versions(db, alice, patient.id)) == 1  # its profiles are back
    patients.update_patient(db, alice, patient.id, mass_kg=80.0)  # and it is live again
    entries = audit.list_entries(db, entity="patient", entity_id=patient.id)
    assert [(e.action, e.actor_id) for e in entries][-3:] == [
        ("delete", alice.id),
        ("restore", root.id),
        ("update", alice.id),
    ]
    assert entries[-2].old["deleted_at"] is not None and entries[-2].new["deleted_at"] is None


def test_patient_update_changes_fields_and_audits_old_and_new(db: Database) -> None:
    alice, _, root = three_users(db)
    patient = new_patient(db, alice, thigh_length_m=0.43)
    updated = patients.update_patient(
        db, alice, patient.id, mass_kg=70.5, thigh_length_m=None, notes="after rehab"
    )
    assert (updated.mass_kg, updated.thigh_length_m, updated.notes) == (70.5, None, "after rehab")
    body = patients.get_patient(db, alice, patient.id).body()
    assert body == Body(mass_kg=70.5, height_m=1.76)
    # giving the current values changes nothing and writes no audit row
    patients.update_patient(db, alice, patient.id, mass_kg=70.5)
    patients.delete_patient(db, root, patient.id)

    entries = audit.list_entries(db, entity="patient", entity_id=patient.id)
    assert [(e.action, e.actor_id) for e in entries] == [
        ("create", alice.id),
        ("update", alice.id),
        ("delete", root.id),
    ]
    create, change, delete = entries
    assert create.old is None and create.new["mass_kg"] == 72.0 and create.new["code"] == "P-001"
    assert change.old == {"mass_kg": 72.0, "thigh_length_m": 0.43, "notes": "left hemiparesis"}
    assert change.new == {"mass_kg": 70.5, "thigh_length_m": None, "notes": "after rehab"}
    assert delete.old["deleted_at"] is None and delete.new["deleted_at"] is not None
    assert all(e.at.tzinfo is not None for e in entries)


def test_a_code_clash_met_only_by_the_unique_index_names_the_clinician(
    db: Database, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A concurrent write can take a code between the check and the insert: the database's
    unique index then refuses it, and the error names whose code it is, like the check's."""
    alice, bob, root = three_users(db)
    new_patient(db, alice, code="P-001")
    new_patient(db, bob, code="P-001")
    mine = new_patient(db, alice, code="P-002")
    # The check sees no clash, as in the moment before a concurrent write commits.
    monkeypatch.setattr(patients, "_code_taken", lambda *args, **kwargs: False)
    with pytest.raises(Conflict, match="'P-001' is already used by this clinician "):
        new_patient(db, alice, code="P-001")
    with pytest.raises(Conflict, match="'P-001' is already used by clinician 'alice' "):
        new_patient(db, root, "P-001", owner_id=alice.id)
    with pytest.raises(Conflict, match="'P-001' is already used by clinician 'bob' "):
        patients.update_patient(db, root, mine.id, owner_id=bob.id, code="P-001")
    assert patients.get_patient(db, alice, mine.id).code == "P-002"


def test_an_admin_hands_a_patient_to_another_clinician(db: Database) -> None:
    """When a clinician leaves, an admin gives their patients (profiles and all) to another."""
    alice, bob, root = three_users(db)
    patient = new_patient(db, alice)
    new_version(db, alice, patient.id, 1.5)
    job = jobs.create_job(db, alice, LearnSpec(), patient_id=patient.id)
    run = episodes.create_episode(db, alice, EpisodeSpec(), {"m": 0}, patient_id=patient.id)
    admins = jobs.create_job(db, root, LearnSpec(), patient_id=patient.id)
    with pytest.raises(Forbidden, match="only an admin"):
        patients.update_patient(db, alice, patient.id, owner_id=bob.id, notes="x")
    new_patient(db, bob, code="P-001")  # bob has a P-001 of his own
    # found mid-transaction, and named as the new clinician's
    with pytest.raises(Conflict, match="'P-001' is already used by clinician 'bob' "):
        patients.update_patient(db, root, patient.id, owner_id=bob.id, notes="x")
    assert patients.get_patient(db, alice, patient.id).notes == "left hemiparesis"  # all or none
    with pytest.raises(Invalid, match="owner_id must be an existing user: there is no user 999"):
        patients.update_patient(db, root, patient.id, owner_id=999)
    # The new code is checked against the new clinician's codes, not the old one's.
    new_patient(db, alice, code="P-002")
    moved = patients.update_patient(db, root, patient.id, owner_id=bob.id, code="P-002")
    assert (moved.owner_id, moved.code) == (bob.id, "P-002")
    assert patients.get_patient(db, alice, patient.id) is None  # hers no more
    assert [p.version for p in profiles.list_versions(db, bob, patient.id)] == [1]
    # Her job and episode for the patient go with it (its body is in them); the admin's stays
    # the admin's, seen by bob as the patient's clinician.
    assert (
        jobs.get_job(db, alice, job.id) is None and episodes.get_episode(db, alice, run.id) is None
    )
    assert jobs.get_job(db, bob, job.id).owner_id == bob.id
    assert episodes.get_episode(db, bob, run.id).owner_id == bob.id
    assert jobs.get_job(db, bob, admins.id).owner_id == root.id
    last = audit.list_entries(db, entity="patient", entity_id=patient.id)[-1]
    assert (last.action, last.actor_id) == ("update", root.id)
    assert last.old == {"code": "P-001", "owner_id": alice.id}
    assert last.new == {"code": "P-002", "owner_id": bob.id}
    users.revoke_token(db, "alice")
    with pytest.raises(Invalid, match="owner_id must be an active user: 'alice' is revoked"):
        patients.update_patient(db, root, patient.id, owner_id=alice.id)
    # made for her: alike
    with pytest.raises(Invalid, match="owner_id must be an active user: 'alice' is revoked"):
        patients.create_patient(db, root, code="P-9", mass_kg=70, height_m=1.7, owner_id=alice.id)


# --- profiles -----------------------------------------------------------------------------------


def test_profiles_are_append_only_with_one_active_version(db: Database) -> None:
    alice, _, _ = three_users(db)
    patient = new_patient(db, alice)
    other = new_patient(db, alice, "P-002")
    v1 = new_version(db, alice, patient.id, 1.50)
    v2 = new_version(db, alice, patient.id, 1.60)
    v3 = new_version(db, alice, patient.id, 1.70, activate=False)
    assert [v.version for v in (v1, v2, v3)] == [1, 2, 3]
    assert new_version(db, alice, other.id, 2.0).version == 1  # numbered per patient

    def state():
        versions = profiles.list_versions(db, alice, patient.id)
        return [(v.version, v.k, v.is_active) for v in versions]

    assert state() == [(1, 1.50, False), (2, 1.60, True), (3, 1.70, False)]
    assert profiles.get_active(db, alice, patient.id).version == 2

    activated = profiles.activate(db, alice, patient.id, 3)
    assert activated.is_active and activated.version == 3
    assert state() == [(1, 1.50, False), (2, 1.60, False), (3, 1.70, True)]
    profiles.activate(db, alice, patient.id, 1)
    assert state() == [(1, 1.50, True), (2, 1.60, False), (3, 1.70, False)]
    assert profiles.get_active(db, alice, other.id).version == 1  # the other patient untouched

    # old versions are readable and unchanged apart from the flag
    old = profiles.get_version(db, alice, patient.id, 2)
    for name in ("id", "k", "t", "slope_deg", "gait", "created_at", "created_by", "job_id"):
        assert getattr(old, name) == getattr(v2, name)
    assert old.weights == (0.5, 0.25, 0.25, 0.0) and old.gait == GAIT
    assert profiles.get_profile(db, alice, v3.id).version == 3
    assert profiles.get_version(db, alice, patient.id, 9) is None
    with pytest.raises(NotFound, match="version 9"):
        profiles.activate(db, alice, patient.id, 9)

    # the database itself refuses a second active version
    with pytest.raises(IntegrityError), db.write() as session:
        session.execute(text("UPDATE profiles SET is_active = :t"), {"t": True})
    with db.engine.connect() as connection:
        assert (
            connection.execute(
                text("SELECT count(*) FROM profiles WHERE patient_id = :p AND is_active = :t"),
                {"p": patient.id, "t": True},
            ).scalar()
            == 1
        )

    with pytest.raises(Invalid, match="first profile version"):
        new_version(db, alice, new_patient(db, alice, "P-003").id, 1.5, activate=False)


def test_profile_audit_records_create_and_activate(db: Database) -> None:
    alice, _, root = three_users(db)
    patient = new_patient(db, alice)
    v1 = new_version(db, alice, patient.id, 1.5)
    v2 = new_version(db, alice, patient.id, 1.6)
    profiles.activate(db, root, patient.id, 1)
    profiles.activate(db, root, patient.id, 1)  # already active: no change, no row

    entries = audit.list_entries(db, entity="profile")
    assert [(e.action, e.entity_id, e.actor_id) for e in entries] == [
        ("create", v1.id, alice.id),
        ("activate", v1.id, alice.id),
        ("create", v2.id, alice.id),
        ("activate", v2.id, alice.id),
        ("activate", v1.id, root.id),
    ]
    assert entries[0].old is None
    assert entries[0].new["k"] == 1.5 and entries[0].new["weights"] == [0.5, 0.25, 0.25, 0.0]
    assert entries[0].new["gait"] == GAIT and entries[0].new["version"] == 1
    assert (entries[1].old, entries[1].new) == ({"active_version": None}, {"active_version": 1})
    assert (entries[3].old, entries[3].new) == ({"active_version": 1}, {"active_version": 2})
    assert (entries[4].old, entries[4].new) == ({"active_version": 2}, {"active_version": 1})


def test_concurrent_saves_get_distinct_versions(db: Database) -> None:
    alice, _, _ = three_users(db)
    patient = new_patient(db, alice)
    errors: list[BaseException] = []

    def save(i: int) -> None:
        try:
            for j in range(3):
                new_version(db, alice, patient.id, 1.0 + i / 10 + j / 100)
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=save, args=(i,)) for i in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    versions = profiles.list_versions(db, alice, patient.id)
    assert [v.version for v in versions] == list(range(1, 19))
    assert sum(v.is_active for v in versions) == 1


def test_a_profile_can_record_its_job(db: Database) -> None:
    alice, bob, _ = three_users(db)
    patient = new_patient(db, alice)
    job = jobs.create_job(db, alice, LearnSpec(), patient_id=patient.id)
    assert new_version(db, alice, patient.id, 1.5, job_id=job.id).job_id == job.id
    other = new_patient(db, alice, "P-002")
    with pytest.raises(Invalid, match="belongs to patient"):
        new_version(db, alice, other.id, 1.5, job_id=job.id)
    bobs = new_patient(db, bob, "B-1")
    with pytest.raises(NotFound, match="no job"):
        new_version(db, bob, bobs.id, 1.5, job_id=job.id)


# --- jobs ---------------------------------------------------------------------------------------


def test_job_updates_store_history_and_checkpoint_together(db: Database) -> None:
    alice, bob, root = three_users(db)
    spec = LearnSpec(n_updates=3, seed=7)
    job = jobs.create_job(db, alice, spec)
    assert (job.status, job.history, job.checkpoint, job.started_at) == ("queued", [], None, None)
    assert jobs.get_job(db, alice, job.id).learn_spec() == spec
    assert jobs.get_job(db, bob, job.id) is None and jobs.get_job(db, root, job.id)
    assert [j.id for j in jobs.list_jobs(db, alice)] == [job.id] and jobs.list_jobs(db, bob) == []

    with pytest.raises(Conflict, match="not running"):
        jobs.append_update(db, job.id, update_record(0).to_dict(), checkpoint_after([]))
    running = jobs.set_status(db, job.id, "running")
    assert running.started_at is not None and running.finished_at is None

    records = [update_record(0), update_record(1)]
    jobs.append_update(db, job.id, records[0].to_dict(), checkpoint_after(records[:1]))
    stored = jobs.append_update(db, job.id, records[1].to_dict(), checkpoint_after(records))
    assert len(stored.history) == 2

    loaded = jobs.load_job(db, job.id)
    assert [UpdateRecord.from_dict(r) for r in loaded.history] == records
    assert loaded.checkpoint == as_json(checkpoint_after(records))
    assert loaded.history[0]["evaluation"]["cost"] == 0.1 + 0.2  # floats exact
    # the checkpoint resumes the learner exactly (numpy's 128-bit RNG state survives)
    resumed = Learner.from_state_dict(loaded.checkpoint)
    assert as_json(resumed.state_dict()) == as_json(checkpoint_after(records))

    # out of order, inconsistent or failing writes change neither history nor checkpoint
    with pytest.raises(Conflict, match="next index is 2"):
        jobs.append_update(db, job.id, records[0].to_dict(), checkpoint_after(records))
    with pytest.raises(Invalid, match="checkpoint holds 2"):
        jobs.append_update(db, job.id, update_record(2).to_dict(), checkpoint_after(records))
    with pytest.raises(Invalid, match="finite"):
        jobs.append_update(db, job.id, update_record(2).to_dict(), {"x": math.nan})

    def fail_commit(session) -> None:
        raise RuntimeError("power cut")

    event.listen(db._sessions, "before_commit", fail_commit)
    try:
        third = [*records, update_record(2)]
        with pytest.raises(RuntimeError, match="power cut"):
            jobs.append_update(db, job.id, third[2].to_dict(), checkpoint_after(third))
    finally:
        event.remove(db._sessions, "before_commit", fail_commit)
    after = jobs.load_job(db, job.id)
    assert after.history == loaded.history and after.checkpoint == loaded.checkpoint

    done = jobs.set_status(db, job.id, "succeeded", result={"theta": [1.5, 0.12]})
    assert done.finished_at is not None and done.result == {"theta": [1.5, 0.12]}
    with pytest.raises(Conflict, match="final"):
        jobs.set_status(db, job.id, "queued")
    with pytest.raises(Conflict, match="not running"):
        jobs.append_update(db, job.id, update_record(2).to_dict(), checkpoint_after(third))


def test_job_status_transitions(db: Database) -> None:
    alice, _, _ = three_users(db)
    job = jobs.create_job(db, alice, LearnSpec())
    with pytest.raises(Conflict, match="queued"):
        jobs.set_status(db, job.id, "succeeded", result={})
    with pytest.raises(Invalid, match="needs a result"):
        jobs.set_status(db, job.id, "succeeded")
    with pytest.raises(Invalid, match="error message"):
        jobs.set_status(db, job.id, "failed")
    with pytest.raises(Invalid, match="status must be one of"):
        jobs.set_status(db, job.id, "paused")
    started = jobs.set_status(db, job.id, "running").started_at
    with pytest.raises(Conflict, match="not running"):
        jobs.set_status(db, job.id, "running")
    failed = jobs.set_status(db, job.id, "failed", error="episode worker died")
    assert (failed.status, failed.error) == ("failed", "episode worker died")
    requeued = jobs.set_status(db, job.id, "queued")  # resume
    assert (requeued.error, requeued.finished_at) == (None, None)
    assert jobs.set_status(db, job.id, "running").started_at == started  # when it first ran
    assert jobs.set_status(db, job.id, "cancelled").status == "cancelled"
    assert jobs.set_status(db, job.id, "queued").status == "queued"
    assert jobs.set_status(db, job.id, "cancelled").finished_at is not None
    with pytest.raises(NotFound):
        jobs.set_status(db, 9999, "running")
    never_ran = jobs.create_job(db, alice, LearnSpec())  # e.g. its checkpoint would not load
    assert jobs.set_status(db, never_ran.id, "failed", error="bad checkpoint").status == "failed"
    assert [j.status for j in jobs.list_jobs(db, alice, status="cancelled")] == ["cancelled"]
    assert [j.id for j in jobs.list_jobs(db, alice, after_id=job.id, limit=1)] == [never_ran.id]
    for bad in ({"limit": 0}, {"limit": True}, {"limit": 1001}, {"after_id": 0}):
        with pytest.raises(Invalid, match=f"^{next(iter(bad))} must be"):
            jobs.list_jobs(db, alice, **bad)


def test_a_deleted_patients_jobs_neither_resume_nor_start_until_it_is_restored(
    db: Database,
) -> None:
    alice, _, _ = three_users(db)
    patient = new_patient(db, alice)
    job = jobs.create_job(db, alice, LearnSpec(), patient_id=patient.id)
    waiting = jobs.create_job(db, alice, LearnSpec(), patient_id=patient.id)  # still queued
    jobs.set_status(db, job.id, "running")
    jobs.set_status(db, job.id, "cancelled")  # as deleting the patient cancels it
    patients.delete_patient(db, alice, patient.id)
    with pytest.raises(NotFound, match=f"patient {patient.id} was deleted"):
        jobs.set_status(db, job.id, "queued")
    assert jobs.load_job(db, job.id).status == "cancelled"  # left as it was
    with pytest.raises(NotFound, match="its jobs do not run"):  # one a delete missed
        jobs.set_status(db, waiting.id, "running")
    assert jobs.load_job(db, waiting.id).status == "queued"
    patients.restore_patient(db, alice, patient.id)
    assert jobs.set_status(db, job.id, "queued").status == "queued"
    assert jobs.set_status(db, waiting.id, "running").status == "running"


def test_a_job_listing_reads_no_checkpoint_and_no_history_unless_asked(db: Database) -> None:
    alice, _, _ = three_users(db)
    job = jobs.create_job(db, alice, LearnSpec(n_updates=3, seed=7))
    jobs.set_status(db, job.id, "running")
    records = [update_record(0)]
    jobs.append_update(db, job.id, records[0].to_dict(), checkpoint_after(records))
    selects: list[str] = []

    def seen(conn, cursor, statement, *rest) -> None:
        if statement.lstrip().upper().startswith("SELECT") and "jobs" in statement:
            selects.append(statement)

    event.listen(db.engine, "before_cursor_execute", seen)
    try:
        full = jobs.list_jobs(db, alice)
        brief = jobs.list_jobs(db, alice, history=False)
    finally:
        event.remove(db.engine, "before_cursor_execute", seen)
    assert len(selects) == 2
    assert "jobs.history" in selects[0] and "jobs.checkpoint" not in selects[0]
    assert "jobs.history" not in selects[1] and "jobs.checkpoint" not in selects[1]
    assert full[0].history == [as_json(records[0].to_dict())]
    assert (brief[0].id, brief[0].status, brief[0].spec) == (job.id, "running", full[0].spec)
    assert repr(brief[0]) == f"Job(id={job.id}, status='running', updates=?)"
    with pytest.raises(DetachedInstanceError):  # left out: never loaded behind the caller's back
        brief[0].history  # noqa: B018
    with pytest.raises(DetachedInstanceError):
        full[0].checkpoint  # noqa: B018


def test_mark_interrupted_on_startup(db: Database) -> None:
    alice, _, _ = three_users(db)
    made = [jobs.create_job(db, alice, LearnSpec()) for _ in range(4)]
    queued, running, succeeded, failed = (j.id for j in made)
    for job_id in (running, succeeded, failed):
        jobs.set_status(db, job_id, "running")
    records = [update_record(0)]
    jobs.append_update(db, running, records[0].to_dict(), checkpoint_after(records))
    jobs.set_status(db, succeeded, "succeeded", result={"theta": [1.0, 0.1]})
    jobs.set_status(db, failed, "failed", error="boom")

    assert jobs.mark_interrupted_on_startup(db) == [queued, running]
    status = {j.id: j.status for j in jobs.list_jobs(db, alice)}
    assert status == {
        queued: "interrupted",
        running: "interrupted",
        succeeded: "succeeded",
        failed: "failed",
    }
    interrupted = jobs.load_job(db, running)
    assert interrupted.finished_at is not None and "server stopped" in interrupted.error
    assert interrupted.checkpoint == as_json(checkpoint_after(records))  # ready to resume from
    assert jobs.mark_interrupted_on_startup(db) == []
    jobs.set_status(db, running, "queued")
    jobs.set_status(db, running, "running")
    record = update_record(1)
    resumed = jobs.append_update(
        db, running, record.to_dict(), checkpoint_after([*records, record])
    )
    assert len(resumed.history) == 2


def test_results_carry_the_stamp_and_a_job_resumes_only_under_its_own(db: Database) -> None:
    """A stamp names the software that made a result; a job with updates made by another
    version (here: by one from before stamps) is not resumed, one without updates is."""
    alice, _, _ = three_users(db)
    patient = new_patient(db, alice)
    job = jobs.create_job(db, alice, LearnSpec(n_updates=3, seed=7))
    profile = profiles.create_version(
        db, alice, patient.id, k=1.5, t=0.1, slope_deg=6.0, weights=CostWeights(), gait={}
    )
    episode = episodes.create_episode(db, alice, EpisodeSpec(), {"m": 0})
    assert job.stamp == profile.stamp == episode.stamp == science_stamp()
    assert science_stamp().startswith(f"exogait {VERSION}, science ")
    jobs.set_status(db, job.id, "running")
    records = [update_record(0)]
    jobs.append_update(db, job.id, records[0].to_dict(), checkpoint_after(records))
    jobs.set_status(db, job.id, "interrupted", error=jobs.SERVER_STOPPED)
    idle = jobs.create_job(db, alice, LearnSpec())
    jobs.set_status(db, idle.id, "interrupted", error=jobs.SERVER_STOPPED)
    with db.write() as session:  # as a database upgraded from before stamps holds them
        session.execute(sa_update(Job).values(stamp=None))
    with pytest.raises(Conflict, match="a version before stamps; this server runs exogait "):
        jobs.set_status(db, job.id, "queued")
    assert jobs.set_status(db, job.id, "cancelled").status == "cancelled"  # still cancellable
    resumed = jobs.set_status(db, idle.id, "queued")  # nothing learned: it starts afresh here
    assert (resumed.status, resumed.stamp) == ("queued", science_stamp())


# --- episodes -----------------------------------------------------------------------------------


def test_episodes(db: Database) -> None:
    alice, bob, root = three_users(db)
    patient = new_patient(db, alice)
    spec = EpisodeSpec(k=1.4, t=0.1, slope_deg=8.0, n_steps=2, patient=Body(72.0, 1.76))
    metrics = {"n_steps": 2, "m": 2, "cost": 0.25, "fall": None, "steps": [{"g_m": 0.14}]}
    episode = episodes.create_episode(db, alice, spec, metrics, patient_id=patient.id)
    stored = episodes.get_episode(db, alice, episode.id)
    assert stored.spec == json.loads(json.dumps(asdict(spec))) and stored.metrics == metrics
    assert stored.patient_id == patient.id
    assert episodes.get_episode(db, bob, episode.id) is None
    assert episodes.get_episode(db, root, episode.id) is not None
    second = episodes.create_episode(db, alice, spec, metrics)
    assert [e.id for e in episodes.list_episodes(db, alice)] == [second.id, episode.id]
    page = episodes.list_episodes(db, alice, limit=1)  # paged back, newest first
    assert [e.id for e in page] == [second.id]
    assert [e.id for e in episodes.list_episodes(db, alice, before_id=page[-1].id)] == [episode.id]
    assert [e.id for e in episodes.list_episodes(db, alice, patient_id=patient.id)] == [episode.id]
    assert episodes.list_episodes(db, bob) == []
    baseline = EpisodeSpec(fixed_step_m=0.1, n_steps=2)
    stored = episodes.create_episode(db, alice, baseline, metrics).spec
    assert (stored["fixed_step_m"], stored["k"], stored["t"]) == (0.1, None, None)
    with pytest.raises(Invalid, match="metrics"):
        episodes.create_episode(db, alice, spec, {"cost": math.inf})
    with pytest.raises(Invalid, match="EpisodeSpec"):
        episodes.create_episode(db, alice, asdict(spec), metrics)
    with pytest.raises(NotFound):
        episodes.create_episode(db, bob, spec, metrics, patient_id=patient.id)


def test_a_patients_clinician_sees_the_jobs_and_episodes_an_admin_ran_for_them(
    db: Database,
) -> None:
    alice, bob, root = three_users(db)
    patient = new_patient(db, alice)
    own = new_patient(db, root, "R-1")  # the admin's own patient
    job = jobs.create_job(db, root, LearnSpec(), patient_id=patient.id)
    other = jobs.create_job(db, root, LearnSpec(), patient_id=own.id)
    loose = jobs.create_job(db, root, LearnSpec())  # no patient: its maker's only
    assert jobs.get_job(db, alice, job.id) is not None
    assert jobs.get_job(db, alice, other.id) is None and jobs.get_job(db, alice, loose.id) is None
    assert [j.id for j in jobs.list_jobs(db, alice)] == [job.id]
    assert jobs.get_job(db, bob, job.id) is None and jobs.list_jobs(db, bob) == []
    assert [j.id for j in jobs.list_jobs(db, root)] == [job.id, other.id, loose.id]
    spec = EpisodeSpec(k=1.4, t=0.1, slope_deg=8.0, n_steps=2, patient=Body(72.0, 1.76))
    metrics = {"n_steps": 2, "m": 2, "cost": 0.25}
    episode = episodes.create_episode(db, root, spec, metrics, patient_id=patient.id)
    episodes.create_episode(db, root, spec, metrics)
    assert episodes.get_episode(db, alice, episode.id) is not None
    assert [e.id for e in episodes.list_episodes(db, alice)] == [episode.id]
    assert episodes.get_episode(db, bob, episode.id) is None
    # and she may keep the job's result as a profile of her patient
    jobs.set_status(db, job.id, "running")
    walked = {"m": 6, "fall": None}  # LearnSpec's 6 steps
    jobs.set_status(db, job.id, "succeeded", result={"theta": [1.5, 0.1], "evaluation": walked})
    saved = profiles.save_job(db, alice, job.id)
    assert saved.job_id == job.id and saved.patient_id == patient.id
    with pytest.raises(Conflict, match=rf"job {job.id} is saved already: profile version 1 "):
        profiles.save_job(db, alice, job.id)  # once: no second, identical version
    # but not a learned gait that fell: it would be her patient's active profile
    fell = jobs.create_job(db, root, LearnSpec(), patient_id=patient.id)
    jobs.set_status(db, fell.id, "running")
    evaluation = {"m": 0, "fall": "swing foot landed behind the stance foot"}
    jobs.set_status(
        db, fell.id, "succeeded", result={"theta": [1.23, -0.2], "evaluation": evaluation}
    )
    with pytest.raises(
        Conflict,
        match=rf"job {fell.id}'s learned gait \[1.23, -0.2\] walked 0 "
        r"of 6 steps \(swing foot landed behind the stance foot\): a gait that",
    ):
        profiles.save_job(db, alice, fell.id)
    assert profiles.get_active(db, alice, patient.id).id == saved.id
    # A job cancelled after some updates saves its best evaluated gait so far; one with none
    # has nothing to save.
    stopped = jobs.create_job(db, root, LearnSpec(), patient_id=patient.id)
    with pytest.raises(Conflict, match=rf"job {stopped.id} is queued: its gait saves once it"):
        profiles.save_job(db, alice, stopped.id)
    jobs.set_status(db, stopped.id, "running")
    history = []
    for i, (theta, cost) in enumerate((([2.0, 0.1], 0.3), ([1.6, 0.12], 0.1), ([1.5, 0.1], 0.2))):
        history.append({"index": i, "theta": theta, "evaluation": {"cost": cost, "m": 6}})
        jobs.append_update(db, stopped.id, history[-1], {"history": history})
    jobs.set_status(db, stopped.id, "cancelled")
    kept = profiles.save_job(db, alice, stopped.id)
    assert (kept.k, kept.t, kept.job_id) == (1.6, 0.12, stopped.id)  # the cheapest update
    with pytest.raises(Conflict, match=rf"job {stopped.id} is saved already: profile version"):
        profiles.save_job(db, alice, stopped.id)
    # Resumed, it learns a better gait: that one saves too, as the next version.
    jobs.set_status(db, stopped.id, "queued")
    jobs.set_status(db, stopped.id, "running")
    history.append({"index": 3, "theta": [1.55, 0.11], "evaluation": {"cost": 0.05, "m": 6}})
    jobs.append_update(db, stopped.id, history[-1], {"history": history})
    jobs.set_status(db, stopped.id, "succeeded", result=history[-1])
    better = profiles.save_job(db, alice, stopped.id)
    assert (better.k, better.t, better.version) == (1.55, 0.11, kept.version + 1)
    with pytest.raises(Conflict, match=rf"is saved already: profile version {better.version} "):
        profiles.save_job(db, alice, stopped.id)
    empty = jobs.create_job(db, root, LearnSpec(), patient_id=patient.id)
    jobs.set_status(db, empty.id, "cancelled")
    with pytest.raises(Conflict, match="cancelled or interrupted with at least one update done"):
        profiles.save_job(db, alice, empty.id)


# --- landscapes ---------------------------------------------------------------------------------


def test_a_landscape_is_found_by_its_key_stamped_and_kept_once(db: Database) -> None:
    key, spec = "ab" * 32, {"slope_deg": 12.0, "k": [1.0, 2.0], "t": [0.1, 0.2]}
    assert landscapes.find_landscape(db, key) is None
    landscapes.save_landscape(db, key, spec, [[0.5, 1.25], [2.0, 0.1 + 0.2]], [[6, 6], [3, 6]])
    kept = landscapes.find_landscape(db, key)
    assert kept is not None and kept.stamp == science_stamp() and kept.spec == spec
    assert (kept.cost, kept.m) == ([[0.5, 1.25], [2.0, 0.1 + 0.2]], [[6, 6], [3, 6]])
    landscapes.save_landscape(db, key, spec, [[9.0]], [[1]])  # a racing second save: no error
    assert landscapes.find_landscape(db, key).cost == kept.cost  # the first one stays
    with pytest.raises(Invalid, match="64-character hex digest"):
        landscapes.save_landscape(db, "short", spec, [[0.5]], [[6]])
    with pytest.raises(Invalid, match="finite"):
        landscapes.save_landscape(db, "cd" * 32, spec, [[math.nan]], [[6]])
    assert landscapes.find_landscape(db, "cd" * 32) is None


# --- durability ---------------------------------------------------------------------------------

CHILD = """
import json, os, signal, sys
from exogait.sessions import Database, patients, users
db = Database(sys.argv[1])
alice = users.get_user_by_name(db, "alice")
print(json.dumps([p.code for p in patients.list_patients(db, alice)]), flush=True)
patients.create_patient(db, alice, code="WRITTEN-BY-CHILD", mass_kg=64.0, height_m=1.62)
os.kill(os.getpid(), signal.SIGKILL)  # dies the moment create_patient has returned
"""


@pytest.mark.slow  # a second Python process, exogait imported: seconds
def test_another_process_sees_committed_data_and_a_killed_one_loses_none(db: Database) -> None:
    alice, _, _ = three_users(db)
    new_patient(db, alice, "A-1")  # this process keeps its pooled connections open
    child = subprocess.run(
        [sys.executable, "-c", CHILD, db.url], capture_output=True, text=True, timeout=60
    )
    assert child.returncode == -signal.SIGKILL, child.stderr
    assert json.loads(child.stdout) == ["A-1"]  # it saw this process's commit
    assert [p.code for p in patients.list_patients(db, alice)] == ["A-1", "WRITTEN-BY-CHILD"]
    assert audit.list_entries(db, entity="patient")[-1].new["code"] == "WRITTEN-BY-CHILD"


LEASE_HOLDER = """
import sys, time
from exogait.sessions.lease import ServerLease
lease = ServerLease(sys.argv[1])
print("held", flush=True)
time.sleep(600)
"""


def test_one_server_lease_per_database_released_even_by_a_killed_process(db: Database) -> None:
    with pytest.raises(Invalid, match="cannot create the server lock"):
        ServerLease("/proc/exogait.sqlite3")  # a directory where no file can be made
    first = ServerLease(db.url)
    with pytest.raises(Conflict, match="another exogait server is serving this database"):
        ServerLease(db.url)
    if db.dialect == "sqlite":  # the same file by a link, as a path or as a URL: one lease
        real = Path(make_url(db.url).database)
        link = real.with_name("link.sqlite3")
        link.symlink_to(real)
        for other in (str(link), f"sqlite:///{link}"):
            with pytest.raises(Conflict, match="another exogait server"):
                ServerLease(other)
    first.release()
    first.release()  # idempotent
    holder = subprocess.Popen(
        [sys.executable, "-c", LEASE_HOLDER, db.url], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(Conflict):
            ServerLease(db.url)
    finally:
        holder.kill()
        holder.wait(timeout=30)
    deadline = time.monotonic() + 10  # PostgreSQL notices the closed connection
    while True:
        try:
            ServerLease(db.url).release()
            break
        except Conflict:
            assert time.monotonic() < deadline, "a killed process kept the lease"
            time.sleep(0.1)


def _end_session_of(lease: ServerLease, url: str) -> None:
    """End the PostgreSQL session holding ``lease`` from outside (as a restart would)."""
    from sqlalchemy import create_engine
    from sqlalchemy.pool import NullPool

    pid = lease._connection.scalar(text("SELECT pg_backend_pid()"))  # type: ignore[union-attr]
    engine = create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as connection:
            assert connection.scalar(text("SELECT pg_terminate_backend(:p)"), {"p": pid})
    finally:
        engine.dispose()


def _lease_holder(url: str) -> int | None:
    """The backend pid holding the server lease of ``url``'s schema, seen without taking it
    (a probe that took it could itself be the other server the holder then finds)."""
    from sqlalchemy import create_engine
    from sqlalchemy.pool import NullPool

    from exogait.sessions.lease import _PG_SERVER_LOCK

    engine = create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as connection:
            return connection.scalar(
                text(
                    "SELECT pid FROM pg_locks WHERE locktype = 'advisory' AND granted "
                    "AND classid::text::bigint = :key AND objid::text::bigint = "
                    "(hashtext(current_schema())::bigint & 4294967295)"
                ),
                {"key": _PG_SERVER_LOCK},
            )
    finally:
        engine.dispose()


def test_postgresql_frees_the_lease_of_a_dead_host_within_about_a_minute(
    postgres_url: str,
) -> None:
    """Only PostgreSQL's own keepalives end the session of a host that died (the client's
    act on the client's socket); the system's default is two hours."""
    lease = ServerLease(postgres_url)
    try:
        seen = {
            name: int(lease._connection.scalar(  # type: ignore[union-attr]
                text("SELECT setting FROM pg_settings WHERE name = :n"), {"n": name}
            ))
            for name in PG_SERVER_KEEPALIVES
        }  # fmt: skip
        assert seen == PG_SERVER_KEEPALIVES
        idle, interval, count = (seen[f"tcp_keepalives_{n}"] for n in ("idle", "interval", "count"))
        assert idle + interval * count <= 90
    finally:
        lease.release()


@pytest.mark.slow  # waits out the lease's 3 s check
def test_a_postgresql_lease_whose_session_ends_is_taken_again_or_reported_lost(
    postgres_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("exogait.sessions.lease.PG_CHECK_S", 0.2)
    lost: list[str] = []
    lease = ServerLease(postgres_url, on_lost=lost.append)
    try:
        first = _lease_holder(postgres_url)
        assert first is not None
        _end_session_of(lease, postgres_url)
        deadline = time.monotonic() + 20
        while _lease_holder(postgres_url) in (None, first):  # taken again, on a new session
            assert time.monotonic() < deadline, "the lease was not taken again"
            time.sleep(0.05)
        with pytest.raises(Conflict):  # another server is refused once more
            ServerLease(postgres_url)
        assert lost == []
        # Another server takes it before this one checks again (its next check in 3 s).
        monkeypatch.setattr("exogait.sessions.lease.PG_CHECK_S", 3.0)
        time.sleep(0.5)
        _end_session_of(lease, postgres_url)
        deadline = time.monotonic() + 2
        while True:  # the ended session's locks go when its backend has exited
            try:
                other = ServerLease(postgres_url)
                break
            except Conflict:
                assert time.monotonic() < deadline
                time.sleep(0.02)
        try:
            deadline = time.monotonic() + 10
            while not lost:
                assert time.monotonic() < deadline, "losing the lease went unnoticed"
                time.sleep(0.05)
            assert "lost its database lease" in lost[0] and len(lost) == 1
        finally:
            other.release()
    finally:
        lease.release()


# --- validation ---------------------------------------------------------------------------------


def test_bad_input_raises_clear_errors(db: Database) -> None:
    alice, _, _ = three_users(db)
    with pytest.raises(Invalid, match="role must be one of clinician, admin"):
        users.create_user(db, "carol", "nurse")
    with pytest.raises(Conflict, match="'alice' already exists"):
        users.create_user(db, "alice", "admin")
    with pytest.raises(Conflict, match="a user named 'Alice' already exists \\(as 'alice'\\)"):
        users.create_user(db, "Alice", "clinician")  # one person typed twice, or a trap
    with pytest.raises(Invalid, match="name must be"):
        users.create_user(db, " ", "clinician")
    assert [u.name for u in users.list_users(db)] == ["alice", "bob", "root"]

    with pytest.raises(Invalid, match=r"mass_kg must be in \[35, 150\], got -70$"):
        new_patient(db, alice, mass_kg=-70.0)
    with pytest.raises(Invalid, match="height_m must be finite"):
        new_patient(db, alice, height_m=math.nan)
    with pytest.raises(Invalid, match="mass_kg must be a number"):
        new_patient(db, alice, mass_kg="70")
    with pytest.raises(Invalid, match="code must be"):
        new_patient(db, alice, code="")
    patient = new_patient(db, alice)
    with pytest.raises(Conflict, match="already used"):
        new_patient(db, alice)
    with pytest.raises(Conflict, match="already used"):  # case aside
        new_patient(db, alice, code="p-001")
    with pytest.raises(Invalid, match="unknown patient field"):
        patients.update_patient(db, alice, patient.id, owner=2)  # owner_id is a field (admins)
    with pytest.raises(Invalid, match="no field"):
        patients.update_patient(db, alice, patient.id)
    with pytest.raises(Invalid, match="thigh_length_m must be in"):
        patients.update_patient(db, alice, patient.id, thigh_length_m=1.5)

    with pytest.raises(Invalid, match="k must be finite"):
        new_version(db, alice, patient.id, math.inf)
    with pytest.raises(Invalid, match="slope_deg must be in"):
        profiles.create_version(
            db, alice, patient.id, k=1.5, t=0.1, slope_deg=35.0, weights=CostWeights(), gait={}
        )
    with pytest.raises(Invalid, match="must not all be zero"):
        profiles.create_version(
            db, alice, patient.id, k=1.5, t=0.1, slope_deg=5.0, weights=(0, 0, 0), gait={}
        )
    for weights in [(1, -1, 0), (1, 100.5, 0)]:  # each weight in [0, MAX_WEIGHT], as the API
        with pytest.raises(Invalid, match=r"w2 must be in \[0, 100\]"):
            profiles.create_version(
                db, alice, patient.id, k=1.5, t=0.1, slope_deg=5.0, weights=weights, gait={}
            )
    with pytest.raises(Invalid, match="n_steps"):
        profiles.create_version(
            db,
            alice,
            patient.id,
            k=1.5,
            t=0.1,
            slope_deg=5.0,
            weights=(1, 0, 0),
            gait={"n_steps": 0},
        )
    with pytest.raises(Invalid, match="gait must be JSON"):
        profiles.create_version(
            db, alice, patient.id, k=1.5, t=0.1, slope_deg=5.0, weights=(1, 0, 0), gait={"x": {1}}
        )
    assert profiles.list_versions(db, alice, patient.id) == []  # nothing half-written

    patients.delete_patient(db, alice, patient.id)
    with pytest.raises(NotFound, match=f"patient {patient.id} was deleted"):
        new_version(db, alice, patient.id, 1.5)
    with pytest.raises(Invalid, match="spec must be a LearnSpec"):
        jobs.create_job(db, alice, LearnSpec().to_dict())
    with pytest.raises(Invalid, match="patient_id must be an integer"):
        patients.get_patient(db, alice, "1")
    with pytest.raises(Invalid, match="actor must be a User"):
        patients.list_patients(db, "alice")
