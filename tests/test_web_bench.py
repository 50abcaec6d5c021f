"""``exogait bench web``'s own machinery, in a real browser: giving the browsers only the CPU
the server leaves (its second five-browser count relies on it), by an idle CPU group where one
can be made and by nice 19 where not.

A module of its own: lowering reaches every chromium this process started, so it must not run
beside test_web.py's shared browser (pytest finishes one module's fixtures before the next).
Nor beside other busy tests (``make test`` runs the browser tests on one process): a browser in
the idle CPU group gets no CPU at all while every core is taken, and waits as long as they are.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, sync_playwright

from exogait.server.bench.browsers import (
    LOWEST_PRIORITY,
    _autogroup,
    _descendants,
    idle_cpu_group,
    lower_browser_priority,
)
from exogait.server.bench.web import CHROMIUM, CHROMIUM_ARGS


def _is_chromium(pid: int) -> bool:
    try:
        return os.path.basename(os.readlink(f"/proc/{pid}/exe")).startswith("chromium")
    except OSError:
        return False


def _threads(pid: int) -> list[int]:
    try:
        return [int(tid) for tid in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return []


def _nice(tid: int) -> int | None:
    try:
        return os.getpriority(os.PRIO_PROCESS, tid)
    except OSError:  # ended meanwhile
        return None


def _autogroup_text(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/autogroup") as f:
            return f.read().strip()
    except OSError:
        return None


def _cpu_cgroup(pid: int) -> str:
    """The process's group in the hierarchy that holds the CPU controller (v1 or v2)."""
    with open(f"/proc/{pid}/cgroup") as f:
        lines = [line.rstrip("\n").split(":", 2) for line in f]
    v1 = [path for _, controllers, path in lines if "cpu" in controllers.split(",")]
    return v1[0] if v1 else next(path for hid, _, path in lines if hid == "0")


@pytest.fixture
def browser() -> Iterator[Browser]:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (make test does, as root)")
    with sync_playwright() as p:
        launched = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = launched.new_page()
            page.set_content("<p>a page, so that a renderer process runs</p>")
            yield launched
        finally:
            launched.close()


def _processes() -> tuple[list[int], list[int]]:
    """This process's chromium descendants, and the others (Playwright's driver)."""
    below = _descendants(os.getpid())
    browsers = [pid for pid in below if _is_chromium(pid)]
    others = [pid for pid in below if pid not in browsers]
    assert len(browsers) >= 2 and others
    return browsers, others


@pytest.mark.slow
@pytest.mark.browser
def test_nice_lowering_reaches_every_browser_process_and_spares_this_one(
    browser: Browser,
) -> None:
    own_nice = os.getpriority(os.PRIO_PROCESS, 0)
    own_group = _autogroup_text(os.getpid())
    browsers, others = _processes()
    before = {pid: _threads(pid) for pid in browsers}
    other_nice = {pid: _nice(pid) for pid in others}

    lowered, how = lower_browser_priority(None)
    assert lowered >= len(browsers) and how == f"nice {LOWEST_PRIORITY}"

    for pid, tids in before.items():
        niceness = {_nice(tid) for tid in tids} - {None}
        assert niceness == {LOWEST_PRIORITY}, (pid, niceness)
        if _autogroup(pid) is not None and _autogroup(pid) != _autogroup(os.getpid()):
            assert _autogroup_text(pid).endswith(f"nice {LOWEST_PRIORITY}")
    assert {pid: _nice(pid) for pid in others} == other_nice
    assert os.getpriority(os.PRIO_PROCESS, 0) == own_nice
    assert _autogroup_text(os.getpid()) == own_group


@pytest.mark.slow
@pytest.mark.browser
def test_idle_group_takes_every_browser_process_only_and_is_removed() -> None:
    if os.geteuid() != 0:
        pytest.skip("an idle CPU group needs root (the bench then uses nice 19, tested above)")
    own_group = _cpu_cgroup(os.getpid())
    with idle_cpu_group() as group:
        if group is None:  # e.g. a container's read-only cgroup file system
            pytest.skip("no CPU cgroup can be made here (the bench then uses nice 19)")
        assert (group / "cpu.idle").read_text().strip() == "1"
        with sync_playwright() as p:
            launched = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                launched.new_page().set_content("<p>a renderer</p>")
                browsers, others = _processes()
                lowered, how = lower_browser_priority(group)
                assert lowered >= len(browsers) and how == "idle CPU priority"
                inside = {int(pid) for pid in (group / "cgroup.procs").read_text().split()}
                assert set(browsers) <= inside
                assert os.getpid() not in inside and not set(others) & inside
                # A process the browser starts later is in the group too.
                page = launched.new_page()
                page.set_content("<p>another renderer</p>")
                later = {pid for pid in _processes()[0] if pid not in browsers}
                assert later and later <= {
                    int(pid) for pid in (group / "cgroup.procs").read_text().split()
                }
            finally:
                launched.close()
        assert _cpu_cgroup(os.getpid()) == own_group
    assert not group.exists()


def test_no_idle_group_outside_a_cgroup_hierarchy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A directory that is not a cgroup (a tmpfs would take any file) yields no group and
    keeps nothing; the bench then falls back to nice 19."""
    plain, lookalike = tmp_path / "plain", tmp_path / "lookalike"
    plain.mkdir()
    lookalike.mkdir()
    (lookalike / "cgroup.procs").write_text("")  # but no cpu.idle made by a kernel
    roots = (str(plain), str(lookalike))
    monkeypatch.setattr("exogait.server.bench.browsers.CPU_CGROUP_ROOTS", roots)
    with idle_cpu_group() as group:
        assert group is None
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["cgroup.procs", "lookalike", "plain"]


def test_a_killed_bench_leaves_no_idle_group_behind() -> None:
    """The empty group of a bench that ended without removing it goes with the next one."""
    if os.geteuid() != 0:
        pytest.skip("an idle CPU group needs root")
    with idle_cpu_group() as group:
        if group is None:
            pytest.skip("no CPU cgroup can be made here")
        stale = group.parent / "exogait-bench-999999999"  # above Linux's largest pid
        stale.mkdir()
    with idle_cpu_group() as again:
        assert again is not None and not stale.exists()
