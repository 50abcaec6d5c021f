"""``exogait users``: accounts and their API tokens, on SQLite and on PostgreSQL."""

from __future__ import annotations

from test_cli import exogait


def test_users_token_list_and_revoke(db_url: str) -> None:
    from exogait.sessions import open_database, users

    db = ["--db", db_url]

    def user(*args: str, code: int = 0) -> list[str]:
        out = exogait("users", *args, *db)
        assert out.exit_code == code, out.stderr
        return out.stdout.strip().splitlines() if code == 0 else [out.stderr.strip()]

    assert user("list") == [
        "no users yet; create one with: exogait users add NAME --role clinician"
    ]
    first = user("add", "alice")[-1]
    user("add", "root", "--role", "admin")
    listing = user("list")
    assert [line.split() for line in listing] == [
        ["id", "name", "role", "token"],  # the id: what the audit log names a user by
        ["1", "alice", "clinician", "active"],
        ["2", "root", "admin", "active"],
    ]
    assert user("revoke", "alice") == ["revoked the token of 'alice'"]
    again = user("revoke", "alice")  # says so, and is no error: the token is revoked
    assert len(again) == 1 and "already revoked" in again[0] and "nothing changed" in again[0]
    listing = user("list")
    assert listing[1].split()[1:4] == ["alice", "clinician", "revoked"] and "active" in listing[2]
    assert first not in "\n".join(listing)  # never a token (nor its hash)

    assert user("add", "alice", code=2)[0].startswith("error: a user named 'alice' already exists")
    reenabled = user("token", "alice")
    assert reenabled[0].startswith("re-enabled clinician 'alice', revoked since ")
    second = reenabled[-1]
    newest = user("token", "alice")
    assert "the old one no longer works" in newest[0]
    assert "active" in user("list")[1]
    with open_database(db_url) as database:
        assert users.authenticate(database, first) is None
        assert users.authenticate(database, second) is None
        assert users.authenticate(database, newest[-1]).name == "alice"

    for args, message in (
        (["token", "nobody"], "error: no user named 'nobody'"),
        (["revoke", "nobody"], "error: no user named 'nobody'"),
        (["add", "bob", "--role", "superuser"], "error: --role must be one of"),
        (["add", "b b"], "error: NAME must be"),
    ):
        (line,) = user(*args, code=2)
        assert line.startswith(message), line
