"""The benchmark's browsers' share of the CPU: an idle CPU cgroup, or nice 19 without one.

``exogait bench web`` counts the poses five browsers receive with every browser process given
only the CPU the server leaves, which is how browsers on the clinicians' own machines stand to
the server. ``idle_cpu_group`` makes the group (root only; cgroup v1 or v2) and
``lower_browser_priority`` moves the browsers into it, or lowers their priority.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path

LOWEST_PRIORITY = 19
"""The nice value the browsers get where no idle CPU group can be made (see ``idle_cpu_group``)."""
CPU_CGROUP_ROOTS = ("/sys/fs/cgroup/cpu", "/sys/fs/cgroup")
"""Where a CPU cgroup can be made: cgroup v1's cpu hierarchy, or the v2 unified hierarchy."""
IDLE_GROUP_RELEASE_S = 10.0
"""How long the removal of the idle group waits for the closed browsers' processes to end."""


def _descendants(root: int) -> list[int]:
    """The process ids below ``root`` in the process tree (Linux ``/proc``)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):  # gone meanwhile
            continue
        children.setdefault(ppid, []).append(int(entry))
    found, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def _browser_processes() -> list[int]:
    """The chromium processes this process started (not Playwright's driver, which counts the
    frames and keeps its priority)."""
    found = []
    for pid in _descendants(os.getpid()):
        with contextlib.suppress(OSError):  # a process that ended meanwhile
            if os.path.basename(os.readlink(f"/proc/{pid}/exe")).startswith("chromium"):
                found.append(pid)
    return found


@contextlib.contextmanager
def idle_cpu_group() -> Iterator[Path | None]:
    """A new CPU cgroup whose tasks run only on CPU that no other task wants (``cpu.idle``),
    removed on exit; None where none can be made (not root, no CPU controller).

    Nice 19 is not enough on this machine's kernel (EEVDF scheduling, Linux 6.6 and later): a
    server thread that wakes waits for a nice-19 browser thread's time slice to end, and the
    server's threads wake for every pose and every hand-over of Python's GIL. Measured over 3 s
    with five nice-19 browsers: 6.2 s of run-queue waiting summed over the server's threads,
    beside 1.5 s of CPU. A waking task preempts an idle one at once.
    """
    group = None
    for root in CPU_CGROUP_ROOTS:
        # A plain directory (tmpfs) under a root that is not a cgroup would take the files.
        if not os.path.exists(f"{root}/cgroup.procs"):
            continue
        for stale in Path(root).glob("exogait-bench-*"):  # left by a bench that was killed
            if not os.path.exists(f"/proc/{stale.name.rsplit('-', 1)[1]}"):
                with contextlib.suppress(OSError):  # still holding a process: kept
                    stale.rmdir()
        candidate = Path(root) / f"exogait-bench-{os.getpid()}"
        try:
            candidate.mkdir()
        except OSError:
            continue
        try:
            with open(candidate / "cpu.idle", "r+") as f:  # r+: the kernel's file, never a new one
                f.write("1")
            group = candidate
            break
        except OSError:
            candidate.rmdir()
    try:
        yield group
    finally:
        if group is not None:
            _release(group)


def _release(group: Path) -> None:
    """Remove the group once its closed browsers have ended; any process still in it is moved
    back to the root group first, so that nothing is left behind."""
    deadline = time.monotonic() + IDLE_GROUP_RELEASE_S
    while True:
        try:
            group.rmdir()
            return
        except OSError:
            if time.monotonic() > deadline:
                break
            time.sleep(0.1)
    with contextlib.suppress(OSError):
        for pid in (group / "cgroup.procs").read_text().split():
            with contextlib.suppress(OSError), open(group.parent / "cgroup.procs", "w") as f:
                f.write(pid)
        group.rmdir()


def lower_browser_priority(group: Path | None) -> tuple[int, str]:
    """Give every browser process this one started only the CPU the server leaves; return how
    many, and how (``"idle CPU priority"`` or ``"nice 19"``).

    With an idle CPU group (``idle_cpu_group``), each browser moves into it, with every thread
    and every process it starts later. Without one (or if it took none), each browser's
    threads and its autogroup get
    nice 19: Playwright starts each browser in a session of its own, and with the kernel's
    autogroup scheduling each session is one group that gets as much CPU as this whole server
    (five software-rendering browsers would take five sixths of the two cores), and chromium
    raises its own render threads to nice -8.
    """
    if group is not None:
        moved = 0
        for pid in _browser_processes():
            try:
                with open(group / "cgroup.procs", "w") as f:
                    f.write(str(pid))
                moved += 1
            except OSError:  # ended meanwhile, or refused (cgroup v1, real-time threads)
                continue
        if moved:
            return moved, "idle CPU priority"
    own_group = _autogroup(os.getpid())
    done = 0
    for pid in _browser_processes():
        try:
            threads = os.listdir(f"/proc/{pid}/task")
        except OSError:
            continue
        autogroup = _autogroup(pid)
        if autogroup is not None and autogroup != own_group:
            with contextlib.suppress(OSError), open(f"/proc/{pid}/autogroup", "w") as f:
                f.write(str(LOWEST_PRIORITY))
        for tid in threads:
            with contextlib.suppress(OSError):  # a thread that ended meanwhile
                os.setpriority(os.PRIO_PROCESS, int(tid), LOWEST_PRIORITY)
        done += 1
    return done, f"nice {LOWEST_PRIORITY}"


def _autogroup(pid: int) -> str | None:
    """The scheduler autogroup of a process, or None without autogroup scheduling."""
    try:
        with open(f"/proc/{pid}/autogroup") as f:
            return f.read().split()[0]
    except (OSError, IndexError):
        return None
