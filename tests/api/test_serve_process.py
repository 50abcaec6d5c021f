"""What needs `exogait serve` as a real process, on SQLite and on PostgreSQL: a server killed
(kill -9) or stopped (SIGTERM, a signal to its process group) mid-job, a second server on
the same database, its worker processes, and its log. Everything else is in process."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import threading
import time
from collections.abc import Iterator

import httpx
import pytest
from serving import EXOGAIT, Server, add_user, free_port, until

from exogait.models.learning import LearnSpec
from exogait.models.patient import Patient
from exogait.sessions.runner import EpisodePool, LearningJob

from .helpers import API, SMALL_JOB, alive, children_of, make_patient, sse_events, wait_for


@pytest.fixture
def stack(db_url: str) -> Iterator[tuple[Server, dict[str, httpx.Client]]]:
    """`exogait serve` on ``db_url`` (two workers, the live view) and a client for alice."""
    token = add_user(db_url, "alice", "clinician")
    server = Server(db_url)
    server.start()
    client = httpx.Client(
        base_url=server.url, headers={"Authorization": f"Bearer {token}"}, timeout=120
    )
    try:
        yield server, {"alice": client}
    finally:
        client.close()
        server.stop()


def test_kill_9_mid_job_then_resume(stack) -> None:
    server, c = stack
    p = make_patient(c["alice"])
    prof = (
        c["alice"]
        .post(f"{API}/patients/{p['id']}/profiles", json={"k": 1.5, "t": 0.1, "slope_deg": 6})
        .json()
    )
    spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 8}
    job_id = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    until(lambda: c["alice"].get(f"{API}/jobs/{job_id}").json()["history"], 120, "no update")
    server.kill()
    server.start()
    job = c["alice"].get(f"{API}/jobs/{job_id}").json()
    assert job["status"] == "interrupted"
    done_before = len(job["history"])
    assert done_before >= 1
    assert c["alice"].get(f"{API}/patients/{p['id']}").json()["code"] == "P001"
    assert c["alice"].get(f"{API}/patients/{p['id']}/profiles/1").json() == prof
    assert c["alice"].post(f"{API}/jobs/{job_id}/resume").status_code == 202
    # Its stream has every update, those before the kill too, each once and in order.
    events = sse_events(c["alice"], job_id)
    job = wait_for(c["alice"], job_id, {"succeeded"})
    assert [e["index"] for k, e in events if k == "update"] == list(range(len(job["history"])))
    assert [k for k, _ in events].count("started") == 1 and events[-1][0] == "end"
    # the resumed history equals an uninterrupted run of the same spec
    learn = LearnSpec(
        **{k: v for k, v in SMALL_JOB.items()},
        n_updates=8,
        patient=Patient(mass_kg=75, height_m=1.75),
    )
    expected = [u.to_dict() for u in LearningJob(learn, EpisodePool(1)).run().history]
    assert job["history"] == json.loads(json.dumps(expected))


def test_a_second_server_on_the_database_leaves_the_first_alone(stack, db_url: str) -> None:
    """Whether it cannot listen (port taken) or finds the database served, a second
    ``serve`` exits with a one-line error before touching any job."""
    server, c = stack
    p = make_patient(c["alice"])
    spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 50}
    job_id = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    wait_for(c["alice"], job_id, {"running"})
    for port, host, message in (
        (server.port, "127.0.0.1", "--port: cannot listen"),
        (free_port(), "no-such-host.invalid", "--host: cannot resolve"),
        (free_port(), "192.0.2.1", "--host: cannot listen"),  # TEST-NET-1: nobody's address
        (free_port(), "127.0.0.1", "--db: another exogait server is serving this database"),
    ):
        second = subprocess.run(
            [EXOGAIT, "serve", "--host", host, "--port", str(port), "--db", db_url, "--no-live"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert second.returncode == 2, second.stdout + second.stderr
        assert message in second.stderr and "Traceback" not in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
    job = c["alice"].get(f"{API}/jobs/{job_id}").json()
    assert job["status"] in ("running", "succeeded")  # never interrupted by the others
    if job["status"] == "running":
        c["alice"].post(f"{API}/jobs/{job_id}/cancel")
        job = wait_for(c["alice"], job_id, {"cancelled", "succeeded"})
    assert job["error"] is None and len(job["history"]) >= 2
    # and the first server's runner still takes new jobs
    small = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 1}
    small_id = c["alice"].post(f"{API}/jobs", json=small).json()["id"]
    assert wait_for(c["alice"], small_id, {"succeeded"})
    # The server's log says so, each line with its UTC time, level and source.
    stamp = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ INFO exogait.jobs: "
    for what in ("queued", "running", "succeeded"):
        assert re.search(f"^{stamp}job {small_id} {what}$", server.output(), re.M), what


def test_sigterm_interrupts_jobs_and_ends_event_streams(stack) -> None:
    """A stopping server does not wait for a job to finish (nor for a client watching it):
    the running and the queued job become interrupted, resumable, their updates kept."""
    server, c = stack
    p = make_patient(c["alice"])
    spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 40}
    running = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    queued = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    until(lambda: c["alice"].get(f"{API}/jobs/{running}").json()["history"], 120, "no update")
    ended: list[tuple[str, dict]] = []
    opened = threading.Event()

    def watch() -> None:
        with c["alice"].stream("GET", f"{API}/jobs/{running}/events") as r:
            kind = None
            for line in r.iter_lines():
                opened.set()
                if line.startswith("event: "):
                    kind = line[7:]
                elif line.startswith("data: "):
                    ended.append((kind, json.loads(line[6:])))

    watcher = threading.Thread(target=watch)
    watcher.start()
    assert opened.wait(60), "the event stream did not open"
    assert server.proc is not None
    start = time.monotonic()
    server.proc.terminate()
    server.proc.wait(timeout=60)
    took = time.monotonic() - start
    watcher.join(timeout=30)
    assert not watcher.is_alive(), "the event stream did not end"
    assert ended and ended[-1][0] == "end" and ended[-1][1]["status"] == "interrupted"
    assert [k for k, _ in ended].count("end") == 1
    assert took < 30, f"the server took {took:.0f} s to stop"  # the job has 40 updates
    server.start()
    for job_id in (running, queued):
        job = c["alice"].get(f"{API}/jobs/{job_id}").json()
        assert job["status"] == "interrupted" and "server stopped" in job["error"]
        *_, (kind, end) = sse_events(c["alice"], job_id)  # replayed from the database
        assert (kind, end["status"], end["error"]) == ("end", "interrupted", job["error"])
    job = c["alice"].get(f"{API}/jobs/{running}").json()
    assert 1 <= len(job["history"]) < 40
    assert c["alice"].post(f"{API}/jobs/{queued}/cancel").json()["status"] == "cancelled"
    assert c["alice"].post(f"{API}/jobs/{running}/resume").status_code == 202
    wait_for(c["alice"], running, {"running"})
    assert c["alice"].post(f"{API}/jobs/{running}/cancel").status_code == 202


@pytest.mark.parametrize(
    "signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c at a terminal", "systemd stop"]
)
def test_a_stop_signal_to_the_whole_process_group_interrupts_the_job(tmp_path, signum) -> None:
    """Ctrl-C at a terminal and a service manager's stop signal every process of the server,
    its workers too: the job is still interrupted after its update in progress, resumable,
    never failed with a broken pool."""
    db_url = f"sqlite:///{tmp_path / 'group.sqlite3'}"
    token = add_user(db_url, "alice", "clinician")
    server = Server(db_url, own_group=True)
    server.start()
    try:
        client = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})
        p = make_patient(client)
        job_id = client.post(
            f"{API}/jobs", json={"patient_id": p["id"], **SMALL_JOB, "n_updates": 40}
        ).json()["id"]
        until(lambda: client.get(f"{API}/jobs/{job_id}").json()["history"], 120, "no update")
        server.signal_group(signum)
        assert server.proc is not None
        # uvicorn stops gracefully, then exits as the signal would have (130 after SIGINT).
        assert server.proc.wait(timeout=60) in (0, -signum, 128 + signum), server.output()
        assert "Traceback" not in server.output(), server.output()
        server.start()
        job = client.get(f"{API}/jobs/{job_id}").json()
        assert job["status"] == "interrupted" and "server stopped" in job["error"], job["error"]
        assert len(job["history"]) >= 1
    finally:
        server.stop()


def test_workers_exit_when_the_server_is_killed(stack) -> None:
    server, c = stack
    p = make_patient(c["alice"])
    spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 30}
    job_id = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    wait_for(c["alice"], job_id, {"running"})
    assert server.proc is not None
    deadline = time.monotonic() + 60
    while len(workers := [w for w in children_of(server.proc.pid) if alive(w)]) < 2:
        assert time.monotonic() < deadline, "the server started no worker processes"
        time.sleep(0.2)
    server.kill()
    until(
        lambda: not any(alive(w) for w in workers),
        15,
        "worker processes outlived the killed server",
    )
