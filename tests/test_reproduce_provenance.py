"""The report's provenance (``exogait.server.reproduce.provenance``): the commit is that of the
checkout holding the layer folders, wherever this package sits."""

import re

from exogait.server.reproduce import provenance
from exogait.sessions.stamp import VERSION, science_stamp


def test_source_root_holds_the_layer_folders() -> None:
    for folder in provenance.SOURCE_FOLDERS:
        assert (provenance.SOURCE_ROOT / folder / "__init__.py").is_file(), folder
    assert (provenance.SOURCE_ROOT / "server" / "reproduce" / "provenance.py").is_file()


def test_source_commit_names_a_commit_or_says_why_not() -> None:
    commit = provenance.source_commit()
    assert re.fullmatch(
        r"[0-9a-f]{40}( \(with uncommitted changes in models, sessions, web, server\)"
        r"| \(whether the layer folders had uncommitted changes is unknown\))?"
        r"|unknown \(not a git checkout\)",
        commit,
    ), commit


def test_stamp_lines_in_order() -> None:
    lines = provenance.stamp("abc", "exogait reproduce --quick", True, 12.4, 2)
    assert list(lines) == [
        "exogait version", "software stamp", "git commit", "command", "date", "mode", "wall time",
    ]  # fmt: skip
    assert lines["exogait version"] == VERSION and lines["software stamp"] == science_stamp()
    assert lines["command"] == "`exogait reproduce --quick`"
    assert lines["mode"].startswith("quick")
    assert lines["wall time"] == "12 s on 2 worker process(es)"


def test_a_status_that_fails_is_not_taken_for_a_clean_tree(monkeypatch) -> None:
    """``git status`` timing out on a loaded machine said nothing about the folders; the
    report said the commit alone, as if they were clean."""
    answers = {"rev-parse": "a" * 40, "status": None}
    monkeypatch.setattr(provenance, "_git", lambda *args: answers[args[0]])
    assert provenance.source_commit() == "a" * 40 + (
        " (whether the layer folders had uncommitted changes is unknown)"
    )
    answers["status"] = ""
    assert provenance.source_commit() == "a" * 40
    answers["status"] = " M models/dmp.py"
    assert provenance.source_commit().endswith(
        "(with uncommitted changes in models, sessions, web, server)"
    )
