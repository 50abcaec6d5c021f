"""What the API's tests share: a patient made, a job's event stream read, a job waited for,
and the processes of a server (read from /proc). Each takes any ``httpx.Client``: the
in-process ``TestClient`` of ``conftest.api`` or a client of a real ``exogait serve``."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import httpx

API = "/api/v1"
SMALL_JOB = {"k0": 2.0, "t0": 0.1, "slope_deg": 6.0, "n_steps": 2, "n_rollouts": 2,
             "robust_runs": 1, "certify_runs": 0}  # fmt: skip
"""A job of seconds: one noise-free episode per candidate, no certification."""

Answer = TypeVar("Answer")


def make_patient(client: httpx.Client, code: str = "P001") -> dict:
    r = client.post(f"{API}/patients", json={"code": code, "mass_kg": 75, "height_m": 1.75})
    assert r.status_code == 201, r.text
    return r.json()


def sse_events(
    client: httpx.Client, job_id: int, last_event_id: int | None = None
) -> list[tuple[str, dict]]:
    """The events of a job's stream; an update's SSE id is checked to be its index."""
    events = []
    headers = {} if last_event_id is None else {"Last-Event-ID": str(last_event_id)}
    with client.stream("GET", f"{API}/jobs/{job_id}/events", headers=headers) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        kind, ident = None, None
        for line in r.iter_lines():
            if line.startswith("id: "):
                ident = int(line[4:])
            elif line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                data = json.loads(line[6:])
                assert ident == (data["index"] if kind == "update" else None)
                events.append((kind, data))
                ident = None
                if kind == "end":
                    break
    return events


def wait_for(client: httpx.Client, job_id: int, statuses: set[str], timeout: float = 240) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"{API}/jobs/{job_id}").json()
        if job["status"] in statuses:
            return job
        time.sleep(0.3)
    raise AssertionError(f"job {job_id} never reached {statuses}: {job['status']}")


def within(seconds: float, call: Callable[[], Answer], what: str) -> Answer:
    """``call()``'s answer, failing naming ``what`` if it takes over ``seconds``: the
    deadline of a request to the in-process app, whose client takes no timeout."""
    answers: list[Answer] = []
    errors: list[BaseException] = []

    def run() -> None:
        try:
            answers.append(call())
        except BaseException as exc:  # re-raised in the test's thread
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)  # (left behind if it never answers)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"{what} took over {seconds} s"
    if errors:
        raise errors[0]
    return answers[0]


def children_of(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"
