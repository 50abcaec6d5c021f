"""The REST API over real HTTP: `exogait serve` as a process, on SQLite and on PostgreSQL."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import get_args

import httpx
import pytest
from serving import EXOGAIT, Server, add_user, free_port, until

from exogait.models.episode import EpisodeSpec, run_episode
from exogait.models.learning import LearnSpec
from exogait.models.patient import Patient
from exogait.models.trajectory import gait_cycle
from exogait.server.api import schemas
from exogait.sessions import Database, open_database
from exogait.sessions import jobs as job_store
from exogait.sessions import users as user_store
from exogait.sessions.errors import DATABASE_UNAVAILABLE
from exogait.sessions.job_events import DATABASE_FAILED, DatabaseJobStore
from exogait.sessions.queue import RECORD_RETRY_S, JobQueue
from exogait.sessions.runner import WORKER_DIED, EpisodePool, LearningJob
from exogait.sessions.stamp import science_stamp
from exogait.sessions.tables import AUDIT_ENTITIES, JOB_STATUSES

API = "/api/v1"
SMALL_JOB = {"k0": 2.0, "t0": 0.1, "slope_deg": 6.0, "n_steps": 2, "n_rollouts": 2}


@pytest.fixture
def stack(db_url: str) -> Iterator[tuple[Server, dict[str, httpx.Client]]]:
    tokens = {
        "alice": add_user(db_url, "alice", "clinician"),
        "bob": add_user(db_url, "bob", "clinician"),
        "root": add_user(db_url, "root", "admin"),
    }
    server = Server(db_url)
    server.start()
    clients = {
        name: httpx.Client(
            base_url=server.url, headers={"Authorization": f"Bearer {tok}"}, timeout=120
        )
        for name, tok in tokens.items()
    }
    clients["anonymous"] = httpx.Client(base_url=server.url, timeout=30)
    try:
        yield server, clients
    finally:
        for c in clients.values():
            c.close()
        server.stop()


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


def test_an_admin_makes_and_hands_over_patients_for_clinicians(stack) -> None:
    _, c = stack
    alice_id = make_patient(c["alice"], code="HO-A")["owner_id"]
    bob_id = make_patient(c["bob"], code="HO-B")["owner_id"]
    body = {"code": "HO-1", "mass_kg": 70, "height_m": 1.7, "owner_id": alice_id}
    made = c["root"].post(f"{API}/patients", json=body)
    assert made.status_code == 201 and made.json()["owner_id"] == alice_id
    pid = made.json()["id"]
    assert c["alice"].get(f"{API}/patients/{pid}").status_code == 200
    refused = c["alice"].post(f"{API}/patients", json=body | {"code": "HO-2", "owner_id": bob_id})
    assert refused.status_code == 403
    assert c["alice"].patch(f"{API}/patients/{pid}", json={"owner_id": bob_id}).status_code == 403
    moved = c["root"].patch(f"{API}/patients/{pid}", json={"owner_id": bob_id})
    assert moved.status_code == 200 and moved.json()["owner_id"] == bob_id
    assert c["alice"].get(f"{API}/patients/{pid}").status_code == 404
    assert c["bob"].get(f"{API}/patients/{pid}").status_code == 200
    gone = c["root"].patch(f"{API}/patients/{pid}", json={"owner_id": 10**6})
    assert gone.status_code == 422 and gone.json()["detail"] == [
        {
            "field": "owner_id",
            "message": "owner_id must be an existing user: there is no user 1000000",
            "type": "invalid",
        }
    ]
    made = c["root"].post(f"{API}/patients", json=body | {"code": "HO-3", "owner_id": 10**6})
    assert made.status_code == 422 and made.json()["detail"][0]["field"] == "owner_id"


def test_health_and_docs_need_no_token(stack) -> None:
    _, c = stack
    assert c["anonymous"].get("/health").json()["status"] == "ok"
    assert c["anonymous"].get("/ready").json()["status"] == "ready"
    assert c["anonymous"].get("/docs").status_code == 200
    schema = c["anonymous"].get("/openapi.json").json()
    assert "/api/v1/jobs" in schema["paths"]
    # The errors as they are answered; the event stream and the CSV as what they are.
    job = schema["paths"]["/api/v1/jobs/{job_id}"]["get"]["responses"]
    assert job["422"]["content"]["application/json"]["schema"]["$ref"].endswith(
        "/ValidationErrorOut"
    )
    assert job["401"]["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorOut")
    events = schema["paths"]["/api/v1/jobs/{job_id}/events"]["get"]["responses"]["200"]
    assert list(events["content"]) == ["text/event-stream"]
    trajectory = schema["paths"]["/api/v1/profiles/{profile_id}/trajectory"]["get"]
    assert set(trajectory["responses"]["200"]["content"]) == {"application/json", "text/csv"}
    refused = trajectory["responses"]["409"]  # a gait that falls is not exported
    assert refused["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorOut")
    assert "403" in schema["paths"]["/api/v1/audit"]["get"]["responses"]  # admins only
    assert {"413", "500", "503"} <= set(job)
    # Only the routes that queue a job can find the queue full.
    full = {(path, verb) for path, ops in schema["paths"].items() for verb, op in ops.items()
            if "429" in op["responses"]}  # fmt: skip
    assert full == {("/api/v1/jobs", "post"), ("/api/v1/jobs/{job_id}/resume", "post")}
    statuses = schema["components"]["schemas"]["JobOut"]["properties"]["status"]["enum"]
    assert tuple(statuses) == get_args(schemas.JobStatus) == JOB_STATUSES
    assert get_args(schemas.AuditEntity) == AUDIT_ENTITIES


def test_auth(stack, db_url: str) -> None:
    _, c = stack
    assert c["anonymous"].get(f"{API}/patients").status_code == 401
    bad = c["anonymous"].get(f"{API}/patients", headers={"Authorization": "Bearer nope"})
    assert bad.status_code == 401
    p = make_patient(c["alice"])
    assert c["alice"].get(f"{API}/patients/{p['id']}").status_code == 200
    assert c["bob"].get(f"{API}/patients/{p['id']}").status_code == 404  # not 403
    assert c["bob"].get(f"{API}/patients").json() == []
    assert [x["id"] for x in c["root"].get(f"{API}/patients").json()] == [p["id"]]
    subprocess.run([EXOGAIT, "users", "revoke", "bob", "--db", db_url], check=True, timeout=60)
    assert c["bob"].get(f"{API}/patients").status_code == 401


def test_patient_crud_and_soft_delete(stack) -> None:
    _, c = stack
    p = make_patient(c["alice"])
    r = c["alice"].patch(f"{API}/patients/{p['id']}", json={"mass_kg": 80, "notes": "T10"})
    assert r.status_code == 200 and r.json()["mass_kg"] == 80
    assert (
        c["alice"]
        .post(f"{API}/patients", json={"code": "P001", "mass_kg": 70, "height_m": 1.7})
        .status_code
        == 409
    )
    assert c["alice"].delete(f"{API}/patients/{p['id']}").status_code == 204
    assert c["alice"].get(f"{API}/patients").json() == []
    assert c["alice"].get(f"{API}/patients/{p['id']}").status_code == 404
    # a deleted patient is found again, and restored
    listed = c["alice"].get(f"{API}/patients", params={"include_deleted": "true"}).json()
    assert [(q["id"], q["deleted_at"] is not None) for q in listed] == [(p["id"], True)]
    assert c["bob"].post(f"{API}/patients/{p['id']}/restore").status_code == 404
    r = c["alice"].post(f"{API}/patients/{p['id']}/restore")
    assert r.status_code == 200 and r.json()["deleted_at"] is None, r.text
    assert c["alice"].get(f"{API}/patients/{p['id']}").json()["mass_kg"] == 80
    r = c["alice"].post(f"{API}/patients/{p['id']}/restore")
    assert r.status_code == 409 and r.json()["detail"] == f"patient {p['id']} is not deleted"


def test_deleting_a_patient_stops_its_learning_jobs(stack) -> None:
    _, c = stack
    p = make_patient(c["alice"])
    spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 40}
    running = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    waiting = c["alice"].post(f"{API}/jobs", json=spec).json()["id"]
    wait_for(c["alice"], running, {"running"})
    assert c["alice"].delete(f"{API}/patients/{p['id']}").status_code == 204
    assert c["alice"].get(f"{API}/jobs/{waiting}").json()["status"] == "cancelled"  # at once
    job = wait_for(c["alice"], running, {"cancelled"})  # after its update in progress
    assert len(job["history"]) < 40
    for job_id in (running, waiting):  # and they say why: nobody pressed Cancel
        assert c["alice"].get(f"{API}/jobs/{job_id}").json()["error"] == (
            f"its patient {p['code']} was deleted"
        )
    cheapest = min(job["history"], key=lambda u: u["evaluation"]["cost"])
    assert job["result"] is None and job["best"]["theta"] == cheapest["theta"]  # stopped
    assert c["alice"].get(f"{API}/jobs/{waiting}").json()["best"] is None  # never ran
    # Neither resumes while the patient is deleted (as no new job starts for it)...
    for job_id in (running, waiting):
        r = c["alice"].post(f"{API}/jobs/{job_id}/resume")
        assert r.status_code == 404 and r.json()["detail"].startswith(
            f"patient {p['id']} was deleted"
        ), r.text
        assert c["alice"].get(f"{API}/jobs/{job_id}").json()["status"] == "cancelled"
    # ...and once it is restored, they do.
    assert c["alice"].post(f"{API}/patients/{p['id']}/restore").status_code == 200
    r = c["alice"].post(f"{API}/jobs/{waiting}/resume")
    assert r.status_code == 202, r.text
    assert c["alice"].post(f"{API}/jobs/{waiting}/cancel").status_code in (200, 202)
    assert wait_for(c["alice"], waiting, {"cancelled"})["error"] is None  # by its user now


def test_profiles_are_versioned_and_trajectory(stack) -> None:
    _, c = stack
    p = make_patient(c["alice"])
    base = f"{API}/patients/{p['id']}/profiles"
    v1 = c["alice"].post(base, json={"k": 1.53, "t": 0.13, "slope_deg": 6}).json()
    v2 = c["alice"].post(base, json={"k": 1.6, "t": 0.12, "slope_deg": 6}).json()
    assert (v1["version"], v2["version"]) == (1, 2)
    versions = c["alice"].get(base).json()
    assert [v["is_active"] for v in sorted(versions, key=lambda v: v["version"])] == [False, True]
    assert c["alice"].get(f"{base}/1").json()["k"] == 1.53  # old version intact
    assert c["alice"].post(f"{base}/1/activate").json()["is_active"]
    assert not c["alice"].get(f"{base}/2").json()["is_active"]
    assert c["bob"].get(base).status_code == 404
    traj = c["alice"].get(f"{API}/profiles/{v1['id']}/trajectory", params={"format": "json"})
    assert traj.status_code == 200, traj.text
    data = traj.json()
    assert data["rate_hz"] == 100 and data["stable"] and data["stamp"] == science_stamp()
    assert len(data["hip_r"]) == len(data["t"]) > 300
    # Walked on the server's workers: the cycle walked here, bit for bit.
    here = gait_cycle(EpisodeSpec(k=1.53, t=0.13, slope_deg=6, patient=Patient(75, 1.75)))
    assert data["hip_r"] == here.angles["hip_r"].tolist() and data["t"] == here.t.tolist()
    csv = c["alice"].get(f"{API}/profiles/{v1['id']}/trajectory", params={"format": "csv"})
    lines = csv.text.strip().splitlines()
    assert lines[0] == "t_s,hip_r_rad,knee_r_rad,hip_l_rad,knee_l_rad"
    assert len(lines) == len(data["t"]) + 1
    assert c["bob"].get(f"{API}/profiles/{v1['id']}/trajectory").status_code == 404
    # Each export is logged: who, when, which format; the log is for admins only.
    log = c["root"].get(f"{API}/audit", params={"entity": "profile", "entity_id": v1["id"]})
    assert log.status_code == 200, log.text
    exported = [e for e in log.json() if e["action"] == "export"]
    assert [e["new"]["format"] for e in exported] == ["json", "csv"]
    assert {e["actor_id"] for e in exported} == {log.json()[0]["actor_id"]}  # alice made it too
    assert exported[0]["new"]["stamp"] == science_stamp()
    # ... and the body the cycle was walked for, in the file too: the patient's record now,
    # so that after an edit of it the same profile exports another cycle, and says so.
    body = {"mass_kg": 75.0, "height_m": 1.75, "thigh_length_m": None, "shank_length_m": None}
    assert data["patient"] == body and all(e["new"]["patient"] == body for e in exported)
    edited = c["alice"].patch(f"{API}/patients/{p['id']}", json={"mass_kg": 95})
    assert edited.status_code == 200, edited.text
    again = c["alice"].get(f"{API}/profiles/{v1['id']}/trajectory").json()
    assert again["patient"] == body | {"mass_kg": 95.0} and again["hip_r"] != data["hip_r"]
    assert c["alice"].get(f"{API}/audit").status_code == 403
    page = c["root"].get(f"{API}/audit", params={"after_id": exported[0]["id"], "limit": 1})
    assert [e["id"] for e in page.json()] == [exported[1]["id"]]
    assert c["root"].get(f"{API}/audit", params={"entity_id": 1}).status_code == 422
    # Accounts made by `exogait users` (here, the test's users) are in the log too, by no user.
    accounts = c["root"].get(f"{API}/audit", params={"entity": "user"}).json()
    made = {e["new"]["name"] for e in accounts if e["action"] == "create"}
    assert {"alice", "root"} <= made and {e["actor_id"] for e in accounts} == {None}


def test_a_gait_that_falls_within_its_cycle_is_not_exported(stack) -> None:
    _, c = stack
    p = make_patient(c["alice"])
    # Table 2's [1.23, -0.2] on 12 degrees: a backward step, refused by physics in step 1.
    base = f"{API}/patients/{p['id']}/profiles"
    bad = c["alice"].post(base, json={"k": 1.23, "t": -0.2, "slope_deg": 12}).json()
    for fmt in ("json", "csv"):
        r = c["alice"].get(f"{API}/profiles/{bad['id']}/trajectory", params={"format": fmt})
        assert r.status_code == 409, r.text
        assert r.json()["detail"] == (
            "profile version 1's gait falls within its first gait cycle (step 1: swing foot"
            " landed behind the stance foot: no step up the slope): not exported"
        )
    log = c["root"].get(f"{API}/audit", params={"entity": "profile", "entity_id": bad["id"]})
    assert "export" not in [e["action"] for e in log.json()]


def test_episode(stack) -> None:
    _, c = stack
    p = make_patient(c["alice"])
    r = c["alice"].post(
        f"{API}/episodes", json={"patient_id": p["id"], "n_steps": 2, "slope_deg": 6}
    )
    assert r.status_code == 200, r.text
    assert r.json()["m"] == 2 and len(r.json()["steps"]) == 2
    assert c["bob"].post(f"{API}/episodes", json={"patient_id": p["id"]}).status_code == 404
    # Walked on the server's worker processes, the same episode as walked here, bit for bit.
    r = c["alice"].post(f"{API}/episodes", json={"k": 1.4, "t": 0.1, "n_steps": 2})
    here = run_episode(EpisodeSpec(k=1.4, t=0.1, n_steps=2, record=False))
    assert r.json()["cost"] == here.cost and r.json()["m"] == here.m == 2
    assert r.json()["stamp"] == science_stamp()
    # Stored: listed newest first, read back whole, another clinician's not found.
    listed = c["alice"].get(f"{API}/episodes").json()
    assert [e["id"] for e in listed] == [r.json()["id"], r.json()["id"] - 1]
    stored = c["alice"].get(f"{API}/episodes/{r.json()['id']}").json()
    assert stored["spec"]["k"] == 1.4 and stored["metrics"]["cost"] == here.cost
    assert stored["stamp"] == science_stamp()  # the server runs this checkout's science
    mine = c["alice"].get(f"{API}/episodes", params={"patient_id": p["id"], "limit": 5})
    assert [e["patient_id"] for e in mine.json()] == [p["id"]]
    older = c["alice"].get(f"{API}/episodes", params={"before_id": r.json()["id"], "limit": 5})
    assert [e["id"] for e in older.json()] == [r.json()["id"] - 1]
    # A mistyped filter is refused, not ignored (it would list every patient's episodes).
    typo = c["alice"].get(f"{API}/episodes", params={"patient": p["id"]})
    assert typo.status_code == 422, typo.text
    (error,) = typo.json()["detail"]
    assert error["field"] == "query.patient" and "patient_id" in error["message"], error
    anonymous = c["anonymous"].get(f"{API}/episodes", params={"patient": 1})
    assert anonymous.status_code == 401  # the token first: no route's parameters for nobody
    assert c["bob"].get(f"{API}/episodes/{r.json()['id']}").status_code == 404
    assert c["bob"].get(f"{API}/episodes").json() == []


def test_job_end_to_end_events_and_profile(stack) -> None:
    server, c = stack
    p = make_patient(c["alice"])
    manual = (
        c["alice"]
        .post(f"{API}/patients/{p['id']}/profiles", json={"k": 1.5, "t": 0.1, "slope_deg": 6})
        .json()
    )
    r = c["alice"].post(f"{API}/jobs", json={"patient_id": p["id"], **SMALL_JOB, "n_updates": 2})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    events = sse_events(c["alice"], job_id)
    assert events[0] == ("started", {"type": "started", "n_updates": 2})
    updates = [e for k, e in events if k == "update"]
    assert [k for k, _ in events] == ["started"] + ["update"] * len(updates) + ["end"]
    assert [e["index"] for e in updates] == list(range(len(updates)))
    assert events[-1][0] == "end" and events[-1][1]["status"] == "succeeded"
    job = wait_for(c["alice"], job_id, {"succeeded"})
    assert len(job["history"]) == len(updates)
    # The server's log says so, each line with its UTC time, level and source.
    stamp = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ INFO exogait.jobs: "
    for what in ("queued", "running", "succeeded"):
        assert re.search(f"^{stamp}job {job_id} {what}$", server.output(), re.M), what
    listed = c["alice"].get(f"{API}/jobs", params={"status": "succeeded", "patient_id": p["id"]})
    assert [j["id"] for j in listed.json()] == [job_id]
    assert c["alice"].get(f"{API}/jobs", params={"status": "running"}).json() == []
    assert c["alice"].get(f"{API}/jobs", params={"patient_id": p["id"] + 1}).json() == []
    assert c["bob"].get(f"{API}/jobs/{job_id}").status_code == 404
    saved = c["alice"].post(f"{API}/jobs/{job_id}/profile", json={})
    assert saved.status_code == 201, saved.text
    assert saved.json()["version"] == 2 and saved.json()["job_id"] == job_id
    assert saved.json()["k"] == pytest.approx(job["result"]["theta"][0])
    assert saved.json()["stamp"] == job["stamp"] == science_stamp()
    best = min(job["history"], key=lambda u: u["evaluation"]["cost"])  # the result is the best
    assert job["result"]["theta"] == best["theta"] and job["result"]["update"] == best["index"]
    # ... and so is the job's "best" (what /profile saves from a stopped job too)
    assert job["best"] == {"update": best["index"], "theta": best["theta"],
                           "evaluation": best["evaluation"]}  # fmt: skip
    light = c["alice"].get(f"{API}/jobs", params={"history": "false", "patient_id": p["id"]})
    assert [j["best"] for j in light.json()] == [None]  # (no history read, no best)
    old = c["alice"].get(f"{API}/patients/{p['id']}/profiles/1").json()
    assert old == manual | {"is_active": False}
    # a finished job's events replay from the database
    replay = sse_events(c["alice"], job_id)
    assert [k for k, _ in replay] == ["started"] + ["update"] * len(updates) + ["end"]
    # a client reconnecting after update 0 gets the rest
    rest = sse_events(c["alice"], job_id, last_event_id=0)
    assert [k for k, _ in rest] == ["update"] * (len(updates) - 1) + ["end"]
    assert [e["index"] for k, e in rest if k == "update"] == list(range(1, len(updates)))
    timing = {"elapsed_s", "eta_s", "stop_reason"}
    for live, stored in zip(updates, (e for k, e in replay if k == "update"), strict=True):
        assert {k: v for k, v in live.items() if k not in timing} == {
            k: v for k, v in stored.items() if k not in timing
        }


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
    assert wait_for(c["alice"], c["alice"].post(f"{API}/jobs", json=small).json()["id"],
                    {"succeeded"})  # fmt: skip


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


def test_a_servers_one_worker_is_a_process_of_its_own(db: Database) -> None:
    """With --workers 1 too, episodes never run in the server's own threads (they would hold
    its GIL, and no time limit could stop them)."""
    before = set(children_of(os.getpid()))
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        [result] = queue.walk([EpisodeSpec(n_steps=1, record=False)])
        assert result.m == 1
        new = set(children_of(os.getpid())) - before
        commands = [Path(f"/proc/{pid}/cmdline").read_bytes() for pid in new]
        assert [c for c in commands if b"spawn_main" in c], commands  # the worker, beside
        # multiprocessing's resource tracker
    finally:
        queue.close()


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


def test_a_job_whose_worker_dies_says_so_in_words_and_the_next_one_runs(db: Database) -> None:
    """A worker killed (as the out-of-memory killer would) fails its job with words a clinician
    can act on, not the executor's; the pool starts fresh workers for the next job."""
    user, _ = user_store.create_user(db, "olga", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)
        first = job_store.create_job(db, user, spec)
        queue.submit(first.id, spec)
        until(lambda: job_store.load_job(db, first.id).history, 60, "no update")
        for process in list(queue._pool._executor._processes.values()):
            os.kill(process.pid, signal.SIGKILL)
        until(lambda: job_store.load_job(db, first.id).status == "failed", 60, "it ran on")
        assert job_store.load_job(db, first.id).error == f"{WORKER_DIED}: resume the job"
        after = LearnSpec(n_steps=1, n_rollouts=2, n_updates=1)
        second = job_store.create_job(db, user, after)
        queue.submit(second.id, after)
        until(lambda: job_store.load_job(db, second.id).status == "succeeded", 120, "not run")
    finally:
        queue.close()


def test_the_runner_outlives_a_job_whose_end_cannot_be_recorded(db: Database) -> None:
    """Someone else ended the job in the database while it ran: recording its updates and
    then its failure is refused (a Conflict each), and the runner takes the next job."""
    user, _ = user_store.create_user(db, "dana", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        spec = LearnSpec(n_steps=1, n_rollouts=2, n_updates=30)
        first = job_store.create_job(db, user, spec)
        queue.submit(first.id, spec)
        until(lambda: job_store.load_job(db, first.id).status == "running", 60, "it never ran")
        events = queue.subscribe(first.id)
        job_store.set_status(db, first.id, "cancelled")
        second = job_store.create_job(db, user, LearnSpec(n_steps=1, n_rollouts=2, n_updates=1))
        queue.submit(second.id, LearnSpec(n_steps=1, n_rollouts=2, n_updates=1))
        until(
            lambda: job_store.load_job(db, second.id).status == "succeeded",
            120,
            "the runner stopped taking jobs",
        )
        assert job_store.load_job(db, first.id).status == "cancelled"
        # Its stream ends with what the database holds, not with the end it refused.
        got = []
        while (event := events.get(timeout=1)) is not None:
            got.append(event)
        end = got[-1]
        assert (end["type"], end["status"]) == ("end", "cancelled"), got
        assert end["error"].startswith("this server's end of the job (failed) was refused: ")
    finally:
        queue.close()


def test_job_ends_the_database_cannot_take_are_recorded_when_it_is_back(
    own_postgres, caplog: pytest.LogCaptureFixture
) -> None:
    """During an outage a waiting job is cancelled (at once, as always: the live view's path)
    and the running job fails on its next update; both ends are written once the database is
    back, the retrying stops, and the runner goes on with the next job."""
    caplog.set_level("INFO", logger="exogait.jobs")
    db = open_database(own_postgres.url.render_as_string(hide_password=False))
    user, _ = user_store.create_user(db, "hal", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)
    try:
        running = job_store.create_job(db, user, spec)
        queue.submit(running.id, spec)
        waiting = job_store.create_job(db, user, spec)
        queue.submit(waiting.id, spec)
        until(lambda: job_store.load_job(db, running.id).history, 60, "no update")
        events = queue.subscribe(running.id)
        assert events is not None
        own_postgres.block()
        assert queue.cancel(waiting.id) == "cancelled"  # taken, though not yet written
        assert queue.subscribe(waiting.id) is None  # its stream has ended
        with pytest.raises(DATABASE_UNAVAILABLE):
            queue.cancel(waiting.id)  # asked again, it tries to write the cancel now
        got = []
        while (event := events.get(timeout=60)) is not None:
            got.append(event)
        assert got[-1]["type"] == "end" and got[-1]["status"] == "failed"
        # In words, without the database's host, port and name that the driver's message has.
        assert got[-1]["error"] == DATABASE_FAILED
        time.sleep(2.5 * RECORD_RETRY_S)  # retried meanwhile, in vain
        own_postgres.unblock()
        until(lambda: queue._recorder is None, 30, "the kept ends were not all written")
        said = [r.getMessage() for r in caplog.records if r.name == "exogait.jobs"]
        for job, status in ((running.id, "failed"), (waiting.id, "cancelled")):
            ends = [m for m in said if m.startswith(f"job {job} {status}")]
            assert len(ends) == 1, said  # once, not at every retry
            assert said.count(f"job {job}: its end ({status}) is recorded now") == 1, said
        assert job_store.load_job(db, waiting.id).status == "cancelled"
        ended = job_store.load_job(db, running.id)
        assert (ended.status, ended.error) == ("failed", got[-1]["error"])
        assert 1 <= len(ended.history) < 30  # the updates saved before the outage
        after = LearnSpec(n_steps=1, n_rollouts=2, n_updates=1)
        last = job_store.create_job(db, user, after)
        queue.submit(last.id, after)
        until(
            lambda: job_store.load_job(db, last.id).status == "succeeded",
            120,
            "the runner stopped taking jobs",
        )
    finally:
        queue.close()
        db.close()


def test_a_stream_opened_while_the_server_stops_ends_at_once(db: Database) -> None:
    user, _ = user_store.create_user(db, "erin", "clinician")
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        spec = LearnSpec(n_steps=6, n_rollouts=5, n_updates=30)  # seconds per update
        job = job_store.create_job(db, user, spec)
        queue.submit(job.id, spec)
        until(lambda: job_store.load_job(db, job.id).history, 120, "no update")
        waiting = job_store.create_job(db, user, spec)
        queue.submit(waiting.id, spec)
        queue.cancel(waiting.id)  # its user cancelled it while it waited
        queue.stop()
        events = queue.subscribe(job.id)  # the job is still in its update in progress
        assert events is not None
        got = []
        while (event := events.get(timeout=1)) is not None:  # at once, not after the update
            got.append(event)
        assert got[-1]["type"] == "end" and got[-1]["status"] == "interrupted"
        assert [e["type"] for e in got].count("end") == 1
    finally:
        queue.close()
    stored = job_store.load_job(db, job.id)
    assert stored.status == "interrupted" and 1 <= len(stored.history) < 30
    assert job_store.load_job(db, waiting.id).status == "cancelled"  # a cancel stays a cancel


def test_a_resume_racing_the_end_of_a_cancel_keeps_its_entry(db: Database) -> None:
    """A job resumed in the moment between its cancel being recorded and its old stream
    ending (another API request) is still held by the queue: cancellable and followable."""
    user, _ = user_store.create_user(db, "fay", "clinician")
    spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)

    class ResumeAtOnce(DatabaseJobStore):
        def finished(self, job_id: int, status: str, result, error) -> None:
            super().finished(job_id, status, result, error)
            if status == "cancelled" and not resumed:
                resumed.append(job_id)
                job_store.set_status(db, job_id, "queued")
                queue.submit(job_id, spec)

    resumed: list[int] = []
    queue = JobQueue(ResumeAtOnce(db), workers=1)
    try:
        blocker = job_store.create_job(db, user, spec)
        queue.submit(blocker.id, spec)
        waiting = job_store.create_job(db, user, spec)
        queue.submit(waiting.id, spec)
        assert queue.cancel(waiting.id)  # recorded at once, and resumed inside that
        assert resumed == [waiting.id] and queue.active(waiting.id)
        assert queue.subscribe(waiting.id) is not None
        assert queue.cancel(blocker.id) and queue.cancel(waiting.id)
    finally:
        queue.close()
    assert job_store.load_job(db, waiting.id).status == "cancelled"


def test_a_cancel_while_the_runner_sets_a_job_up_ends_it_before_it_runs(
    db: Database, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The user's cancel lands after the worker took the job from the queue but before it
    started: the job ends cancelled without running, and the cancel says it was taken."""
    import exogait.sessions.queue as queue_module

    user, _ = user_store.create_user(db, "gus", "clinician")
    spec = LearnSpec(n_steps=2, n_rollouts=2, n_updates=30)
    job = job_store.create_job(db, user, spec)
    outcomes, streams = [], []
    real = queue_module.LearningJob

    def set_up(*args, **kwargs):  # in the worker, after it took the job from the queue
        streams.append(queue.subscribe(job.id))
        outcomes.append(queue.cancel(job.id))
        return real(*args, **kwargs)

    monkeypatch.setattr(queue_module, "LearningJob", set_up)
    queue = JobQueue(DatabaseJobStore(db), workers=1)
    try:
        queue.submit(job.id, spec)
        until(lambda: streams, 60, "the worker did not take the job")
        assert streams[0] is not None
        got = []
        while (event := streams[0].get(timeout=60)) is not None:
            got.append(event)
    finally:
        queue.close()
    assert outcomes == ["requested"]
    assert got == [{"type": "end", "status": "cancelled"}]
    stored = job_store.load_job(db, job.id)
    assert (stored.status, stored.started_at, stored.history) == ("cancelled", None, [])


def test_full_queue_answers_429(db_url: str) -> None:
    token = add_user(db_url, "carol", "clinician")
    server = Server(db_url, queue_size=1)
    server.start()
    try:
        with httpx.Client(
            base_url=server.url, timeout=60, headers={"Authorization": f"Bearer {token}"}
        ) as c:
            p = make_patient(c)
            spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 30}
            first = c.post(f"{API}/jobs", json=spec)
            wait_for(c, first.json()["id"], {"running"})
            second = c.post(f"{API}/jobs", json=spec)
            assert second.status_code == 202
            third = c.post(f"{API}/jobs", json=spec)
            assert third.status_code == 429
            assert int(third.headers["Retry-After"]) > 0
            assert c.get(f"{API}/jobs/{second.json()['id']}").json()["status"] == "queued"
            # More event streams than the API has worker threads (40), all waiting on the
            # queued job, do not hold the API up: streams wait on the event loop.
            with httpx.Client(base_url=server.url, timeout=10, headers=c.headers) as s:
                streams = [
                    s.send(
                        s.build_request("GET", f"{API}/jobs/{second.json()['id']}/events"),
                        stream=True,
                    )
                    for _ in range(45)
                ]
                try:
                    assert all(r.status_code == 200 for r in streams)
                    assert c.get(f"{API}/patients", timeout=10).status_code == 200
                finally:
                    for r in streams:
                        r.close()
            # A waiting job cancels at once, and its place in the queue is free again.
            cancel = c.post(f"{API}/jobs/{second.json()['id']}/cancel")
            assert cancel.status_code == 200, cancel.text
            assert cancel.json()["status"] == "cancelled"
            assert not cancel.json()["cancel_requested"]
            assert c.get(f"{API}/jobs/{second.json()['id']}").json()["status"] == "cancelled"
            assert sse_events(c, second.json()["id"])[-1][1]["status"] == "cancelled"
            fourth = c.post(f"{API}/jobs", json=spec)
            assert fourth.status_code == 202, fourth.text
            assert c.post(f"{API}/jobs/{fourth.json()['id']}/cancel").status_code == 200
            # A running one ends after its update in progress: 202, and the job says so.
            cancel = c.post(f"{API}/jobs/{first.json()['id']}/cancel")
            assert cancel.status_code == 202, cancel.text
            # (cancelled already if its update in progress ended since: a small window)
            status = cancel.json()["status"]
            assert status in ("running", "cancelled")
            assert cancel.json()["cancel_requested"] == (status == "running")
            job = c.get(f"{API}/jobs/{first.json()['id']}").json()
            assert job["cancel_requested"] == (job["status"] == "running")
            job = wait_for(c, first.json()["id"], {"cancelled"}, 120)
            assert job["status"] == "cancelled" and not job["cancel_requested"]
    finally:
        server.stop()


def test_jobs_list_pages_and_leaves_histories_out(stack) -> None:
    _, c = stack
    p = make_patient(c["alice"])
    spec = {"patient_id": p["id"], **SMALL_JOB, "n_updates": 1}
    ids = [c["alice"].post(f"{API}/jobs", json=spec).json()["id"] for _ in range(3)]
    for job_id in ids:
        wait_for(c["alice"], job_id, {"succeeded"})
    full = c["alice"].get(f"{API}/jobs").json()
    assert [j["id"] for j in full] == ids and all(len(j["history"]) == 2 for j in full)
    page = c["alice"].get(f"{API}/jobs", params={"limit": 2}).json()
    assert [j["id"] for j in page] == ids[:2]
    rest = c["alice"].get(f"{API}/jobs", params={"limit": 2, "after_id": ids[1]}).json()
    assert [j["id"] for j in rest] == ids[2:]
    assert c["alice"].get(f"{API}/jobs", params={"after_id": ids[2]}).json() == []
    brief = c["alice"].get(f"{API}/jobs", params={"history": "false"}).json()
    assert [j["history"] for j in brief] == [None] * 3
    assert [{**j, "history": None, "best": None} for j in full] == brief  # (no history read)
    assert c["bob"].get(f"{API}/jobs", params={"limit": 2}).json() == []
    # only the list's histories may be null
    schemas_ = c["alice"].get("/openapi.json").json()["components"]["schemas"]
    assert schemas_["JobOut"]["properties"]["history"]["type"] == "array"
    assert {"type": "null"} in schemas_["JobListed"]["properties"]["history"]["anyOf"]


def test_patients_list_pages(stack) -> None:
    _, c = stack
    ids = [make_patient(c["alice"], code=f"PG-{i}")["id"] for i in range(3)]
    mine = [p["id"] for p in c["alice"].get(f"{API}/patients").json()]
    assert mine[-3:] == ids
    page = c["alice"].get(f"{API}/patients", params={"limit": 2, "after_id": ids[0]}).json()
    assert [p["id"] for p in page] == ids[1:]
    assert c["alice"].get(f"{API}/patients", params={"after_id": ids[2]}).json() == []


def test_a_database_outage_is_a_503_with_retry_after(own_postgres) -> None:
    db_url = own_postgres.url.render_as_string(hide_password=False)
    token = add_user(db_url, "alice", "clinician")
    server = Server(db_url)
    server.start()
    try:
        headers = {"Authorization": f"Bearer {token}"}
        assert httpx.get(f"{server.url}{API}/patients", headers=headers).status_code == 200
        assert httpx.get(f"{server.url}/ready").json()["status"] == "ready"
        signed = httpx.post(f"{server.url}/live/signin", data={"token": token})
        assert signed.status_code == 303
        own_postgres.drop()  # the database goes away under the running server
        r = httpx.get(f"{server.url}{API}/patients", headers=headers)
        assert r.status_code == 503, r.text
        assert r.json() == {"detail": "the database is unavailable; try again later"}
        assert int(r.headers["Retry-After"]) > 0
        # A clinician's browser is told in words, on the sign-in page, not in JSON.
        for answer in (
            httpx.post(f"{server.url}/live/signin", data={"token": token}),
            httpx.get(f"{server.url}/live/", cookies=signed.cookies),
        ):
            assert answer.status_code == 503 and int(answer.headers["Retry-After"]) > 0
            assert answer.headers["content-type"].startswith("text/html")
            assert "The database is unavailable; try again in a moment." in answer.text
        assert httpx.get(f"{server.url}/health").status_code == 200  # the server lives on
        # ... but is not ready: a load balancer sends its clinicians elsewhere.
        ready = httpx.get(f"{server.url}/ready")
        assert ready.status_code == 503 and "unavailable" in ready.json()["detail"]
        own_postgres.recreate()  # back, but empty: answering from it would be 500s
        ready = httpx.get(f"{server.url}/ready")
        assert ready.status_code == 503 and "holds no schema" in ready.json()["detail"], ready.text
        # Every route says so too (its table is missing), logged once, with no traceback.
        for _ in range(3):
            r = httpx.get(f"{server.url}{API}/patients", headers=headers)
            assert r.status_code == 503 and "holds no schema" in r.json()["detail"], r.text
            page = httpx.get(f"{server.url}/live/", cookies=signed.cookies)  # the live view's too
            assert page.status_code == 503 and "holds no schema" in page.text, page.text
        output = server.output()
        assert "Traceback" not in output and output.count("holds no schema") == 1, output
    finally:
        server.stop()


def test_an_unexpected_error_is_a_500_logged_once(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Logged by the API with its traceback, and not again by the server (Starlette's own
    handler raises the error on to uvicorn, which logs it a second time)."""
    import uvicorn

    from exogait.server.app import create_app

    app = create_app(f"sqlite:///{tmp_path / 'x.sqlite3'}", workers=1, live_port=None)

    async def boom() -> None:
        raise RuntimeError("a bug")

    app.add_api_route("/boom", boom)
    port = free_port()
    # log_config None: uvicorn's loggers reach the root logger, and caplog, unformatted.
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="info", log_config=None)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        until(lambda: server.started, 60, "the server to start")
        with caplog.at_level("INFO"):
            r = httpx.get(f"http://127.0.0.1:{port}/boom")
        assert r.status_code == 500
        assert r.json() == {"detail": "internal error; it has been logged"}
        errors = [rec for rec in caplog.records if rec.levelname == "ERROR"]
        assert [(rec.name, rec.getMessage()) for rec in errors] == [
            ("exogait.api", "unexpected error")
        ]
        assert errors[0].exc_info is not None and "a bug" in str(errors[0].exc_info[1])
    finally:
        server.should_exit = True
        thread.join(timeout=60)


def test_a_sqlite_file_deleted_under_the_server_is_an_outage_not_a_new_database(
    tmp_path,
) -> None:
    """Its connections would write on into the vanished file (every write lost at the next
    start) and a new one would make an empty database in its place."""
    path = tmp_path / "gone.sqlite3"
    token = add_user(f"sqlite:///{path}", "alice", "clinician")
    server = Server(f"sqlite:///{path}", extra_args=("--no-live",))
    server.start()
    try:
        client = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})
        make_patient(client)
        for suffix in ("", "-wal", "-shm"):
            Path(f"{path}{suffix}").unlink(missing_ok=True)
        refused = client.post(f"{API}/patients", json={"code": "LOST", "mass_kg": 70,
                                                       "height_m": 1.7})  # fmt: skip
        assert refused.status_code == 503, refused.text
        assert "an administrator must restore it" in refused.json()["detail"]
        assert "Retry-After" not in refused.headers  # waiting brings nothing back
        ready = client.get("/ready")
        assert ready.status_code == 503 and "deleted or replaced" in ready.json()["detail"]
        assert not path.exists()  # no new, empty database in its place
        assert "was deleted or replaced" in server.output()
    finally:
        server.stop()


def test_a_server_that_lost_its_lease_answers_503_and_is_not_ready(tmp_path) -> None:
    """Another server took the database (its lease lost): this one must not go on queueing
    jobs it can never run, nor say it is ready."""
    from exogait.server.bench.web import InProcessServer, signed_in_cookie
    from exogait.sessions.launch import launch
    from exogait.sessions.queue import Stopped

    db_url = f"sqlite:///{tmp_path / 'lost.sqlite3'}"
    token = add_user(db_url, "alice", "clinician")
    server = InProcessServer(db_url)
    try:
        client = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"})
        patient = make_patient(client)
        cookie = signed_in_cookie(server.url, token)
        alice = user_store.authenticate(server.app.state.exogait.db, token)
        server.app.state.exogait.lease.on_lost("another server took this database")
        for method, path in (("get", "/patients"), ("post", "/jobs"), ("get", "/episodes")):
            r = client.request(method, f"{API}{path}", json={"patient_id": patient["id"],
                                                             **SMALL_JOB})  # fmt: skip
            assert r.status_code == 503, (path, r.text)
            assert "another server took this database" in r.json()["detail"]
        ready = client.get("/ready")
        assert ready.status_code == 503 and "restarted" in ready.json()["detail"]
        assert client.get("/health").status_code == 200  # alive, though not serving
        # The live view neither: its page, and a job started from a tab already open.
        page = httpx.get(f"{server.url}/live/", headers={"Cookie": cookie})
        assert page.status_code == 503, page.text
        state = server.app.state.exogait
        with pytest.raises(Stopped):
            launch(state.db, state.jobs, alice, LearnSpec(), patient["id"])
        assert job_store.list_jobs(state.db, alice) == []  # none recorded
    finally:
        server.close()


BAD_REQUESTS = [
    ("post", "/patients", {"code": "X", "mass_kg": "nan", "height_m": 1.7}, "mass_kg"),
    ("post", "/patients", {"code": "X", "mass_kg": 500, "height_m": 1.7}, "mass_kg"),
    ("post", "/patients", {"code": "X", "mass_kg": 70, "height_m": 1.7, "extra": 1}, "extra"),
    ("post", "/patients", {"code": "a b", "mass_kg": 70, "height_m": 1.7}, "code"),
    ("patch", "/patients/{pid}", {"height_m": 9}, "height_m"),
    ("post", "/patients/{pid}/profiles", {"k": 1.5, "t": 0.1, "slope_deg": 25}, "slope_deg"),
    ("post", "/patients/{pid}/profiles", {"k": 1e9, "t": 0.1, "slope_deg": 5}, "k"),
    (  # the live view's most steps (limits.MAX_VIEWED_STEPS) bounds a profile's N
        "post",
        "/patients/{pid}/profiles",
        {"k": 1.5, "t": 0.1, "slope_deg": 5, "gait": {"n_steps": 21}},
        "gait.n_steps",
    ),
    (
        "post",
        "/patients/{pid}/profiles",
        {"k": 1.5, "t": 0.1, "slope_deg": 5, "weights": {"w1": -1}},
        "weights.w1",
    ),
    ("post", "/episodes", {"k": "inf"}, "k"),
    ("post", "/episodes", {"weights": {"w1": 1}}, "weights.w2"),  # all three or none
    ("post", "/episodes", {"n_steps": 0}, "n_steps"),
    ("post", "/episodes", {"cost_form": "raw"}, "cost_form"),
    # strict types: a boolean is not a count, a string not a number, 6.0 not an integer
    ("post", "/episodes", {"n_steps": True}, "n_steps"),
    ("post", "/episodes", {"n_steps": 6.0}, "n_steps"),
    ("post", "/episodes", {"k": "1.5"}, "k"),
    ("post", "/patients", {"code": "S", "mass_kg": "70", "height_m": 1.7}, "mass_kg"),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "sigma": [0.1]}, "sigma"),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "n_rollouts": 1}, "n_rollouts"),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "lam": 0}, "lam"),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "sigma": [-1, 0.1]}, "sigma.0"),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "n_updates": 0}, "n_updates"),
    ("post", "/jobs", {"patient_id": 1, "k0": 9, "t0": 0.1}, "k0"),
    ("get", "/profiles/1/trajectory?format=xml", None, "format"),
    # ids in a body are bounded as in a path (PostgreSQL's integer): a 422, not a 500
    ("post", "/episodes", {"patient_id": 2**31}, "patient_id"),
    ("post", "/episodes", {"patient_id": 10**20}, "patient_id"),
    ("post", "/jobs", {"patient_id": 2**31, "k0": 2, "t0": 0.1}, "patient_id"),
    # k and t with a fixed step would be ignored: refused, as by the CLI
    ("post", "/episodes", {"fixed_step_m": 0.1, "t": 0.1}, "t"),
    ("get", "/patients/abc", None, "patient_id"),
    ("get", "/patients/100000000000000000000", None, "patient_id"),
    ("get", "/jobs/0", None, "job_id"),
    ("get", "/jobs?status=paused", None, "status"),
    ("get", "/jobs?limit=0", None, "limit"),
    ("get", "/jobs?limit=1001", None, "limit"),
    ("get", "/jobs?after_id=0", None, "after_id"),
    ("get", "/jobs?history=maybe", None, "history"),
    ("get", "/patients?limit=1001", None, "limit"),
    ("get", "/patients?after_id=0", None, "after_id"),
    # PostgreSQL cannot store a NUL character: refused alike on both databases
    ("post", "/patients", {"code": "N", "mass_kg": 70, "height_m": 1.7, "notes": "\x00"}, "notes"),
    ("patch", "/patients/{pid}", {"notes": "a\x00b"}, "notes"),
    ("patch", "/patients/{pid}", {"code": None}, "code"),  # only a segment length clears
    ("patch", "/patients/{pid}", {"thigh_length_m": 0.69}, "thigh_length_m"),  # storage layer
    ("patch", "/patients/{pid}", {}, ""),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "sigma": [0, 0]}, "sigma"),
    ("post", "/jobs/999999/cancel", {"x": 1}, ""),  # a route that takes no body
    ("post", "/patients/{pid}/restore", {"reason": "typo"}, ""),
]


def test_bad_input_is_422_naming_the_field(stack) -> None:
    server, c = stack
    pid = make_patient(c["alice"])["id"]
    for method, path, body, field_name in BAD_REQUESTS:
        url = API + path.format(pid=pid)
        r = c["alice"].request(method, url, json=body)
        assert r.status_code == 422, (path, body, r.status_code, r.text)
        errors = r.json()["detail"]
        assert isinstance(errors, list) and all(set(e) == {"field", "message", "type"}
                                                for e in errors), (path, errors)  # fmt: skip
        fields = [e["field"] for e in errors]
        assert any(f.endswith(field_name) for f in fields), (path, fields)
    r = c["alice"].post(f"{API}/jobs/999999/cancel", json={"x": 1})
    assert r.json()["detail"][0]["message"] == "POST /api/v1/jobs/{job_id}/cancel takes no body"
    # malformed JSON is a 422 too, never a 500
    r = c["alice"].post(
        f"{API}/patients", content=b"{not json", headers={"content-type": "application/json"}
    )
    assert r.status_code == 422 and r.json()["detail"] == [{
        "field": "",  # (pydantic's location is the character it stopped at, 1)
        "message": "the body is not valid JSON at character 1: Expecting property name "
                   "enclosed in double quotes",
        "type": "json_invalid",
    }]  # fmt: skip
    # a body past 1 MiB is refused unread
    huge = b'{"code": "' + b"x" * (2 << 20) + b'", "mass_kg": 70, "height_m": 1.7}'
    r = c["alice"].post(
        f"{API}/patients", content=huge, headers={"content-type": "application/json"}
    )
    assert r.status_code == 413 and r.json()["detail"] == "the request body is over 1024 kB"

    def chunked(body: bytes) -> Iterator[bytes]:  # no Content-Length: read as it comes
        yield from (body[i : i + 65536] for i in range(0, len(body), 65536))

    # ... and so is a chunked one once 1 MiB of it has come, token or not: FastAPI would read
    # the whole body before it checks the token
    for client in (c["anonymous"], c["alice"]):
        r = client.post(f"{API}/patients", content=chunked(huge),
                        headers={"content-type": "application/json"})  # fmt: skip
        assert r.status_code == 413 and r.json()["detail"] == "the request body is over 1024 kB"
    small = b'{"code": "CH1", "mass_kg": 70, "height_m": 1.7}'
    r = c["alice"].post(f"{API}/patients", content=chunked(small),
                        headers={"content-type": "application/json"})  # fmt: skip
    assert r.status_code == 201, r.text
    # A route that takes no body refuses one before it answers, the event stream too (it
    # would read it on while it streams, for a disconnect), without an error in the log.
    job = c["alice"].post(f"{API}/jobs", json={"patient_id": r.json()["id"], **SMALL_JOB,
                                               "n_updates": 2})  # fmt: skip
    assert job.status_code == 202, job.text
    events = f"{API}/jobs/{job.json()['id']}/events"
    r = c["alice"].request("GET", events, content=chunked(b'{"from": 3}'))
    assert r.status_code == 422 and r.json()["detail"][0]["message"] == (
        "GET /api/v1/jobs/{job_id}/events takes no body"
    )
    r = c["alice"].request("GET", events, content=chunked(huge))
    assert r.status_code == 413 and r.json()["detail"] == "the request body is over 1024 kB"
    assert "ERROR" not in server.output(), server.output()
    # An empty JSON object, as some clients send with every POST, says nothing: taken.
    r = c["alice"].post(f"{API}/patients/{pid}/restore", json={})
    assert r.status_code == 409 and r.json()["detail"] == f"patient {pid} is not deleted"
