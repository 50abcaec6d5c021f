"""``exogait bench web``'s own machinery, in a real browser: putting the browsers at the lowest
CPU priority (its second five-browser count relies on it).

A module of its own: lowering reaches every chromium this process started, so it must not run
beside test_web.py's shared browser (pytest finishes one module's fixtures before the next).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

from exogait.web.bench import (
    CHROMIUM,
    CHROMIUM_ARGS,
    LOWEST_PRIORITY,
    _autogroup,
    _descendants,
    lower_browser_priority,
)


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


def test_lowering_reaches_every_browser_process_and_spares_this_one() -> None:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (make test does, as root)")
    own_nice = os.getpriority(os.PRIO_PROCESS, 0)
    own_group = _autogroup_text(os.getpid())
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page()
            page.set_content("<p>a page, so that a renderer process runs</p>")
            below = _descendants(os.getpid())
            browsers = [pid for pid in below if _is_chromium(pid)]
            others = [pid for pid in below if pid not in browsers]  # Playwright's driver
            assert len(browsers) >= 2 and others
            before = {pid: _threads(pid) for pid in browsers}
            other_nice = {pid: _nice(pid) for pid in others}

            assert lower_browser_priority() >= len(browsers)

            for pid, tids in before.items():
                niceness = {_nice(tid) for tid in tids} - {None}
                assert niceness == {LOWEST_PRIORITY}, (pid, niceness)
                if _autogroup(pid) is not None and _autogroup(pid) != _autogroup(os.getpid()):
                    assert _autogroup_text(pid).endswith(f"nice {LOWEST_PRIORITY}")
            assert {pid: _nice(pid) for pid in others} == other_nice
        finally:
            browser.close()
    assert os.getpriority(os.PRIO_PROCESS, 0) == own_nice
    assert _autogroup_text(os.getpid()) == own_group
