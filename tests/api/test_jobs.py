"""``/api/v1/jobs``: a learning job queued, followed (its events), listed, cancelled and
saved as a profile; a full queue."""

from __future__ import annotations

import pytest
from serving import add_user

from exogait.sessions.stamp import science_stamp

from .helpers import API, SMALL_JOB, make_patient, sse_events, wait_for, within
from .in_process import InProcess, in_process


def test_job_end_to_end_events_and_profile(
    api: InProcess, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level("INFO", logger="exogait.jobs")
    c = api.clients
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
    # The server's log says so (each line with its UTC time, level and source in serve's
    # output: test_serve_process.py).
    said = [(r.levelname, r.getMessage()) for r in caplog.records if r.name == "exogait.jobs"]
    for what in ("queued", "running", "succeeded"):
        assert ("INFO", f"job {job_id} {what}") in said, (what, said)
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


@pytest.mark.slow
def test_jobs_list_pages_and_leaves_histories_out(api: InProcess) -> None:
    c = api.clients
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


@pytest.mark.slow
def test_full_queue_answers_429(migrated_db_url: str) -> None:
    db_url = migrated_db_url
    token = add_user(db_url, "carol", "clinician")
    with in_process(db_url, {"carol": token}, queue_size=1) as api:
        c = api.clients["carol"]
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
        s = api.client(dict(c.headers))  # (not `with`: that would start the app again)
        streams = [
            s.send(s.build_request("GET", f"{API}/jobs/{second.json()['id']}/events"), stream=True)
            for _ in range(45)
        ]
        try:
            assert all(r.status_code == 200 for r in streams)
            answer = within(10, lambda: c.get(f"{API}/patients"), "a request beside them")
            assert answer.status_code == 200
        finally:
            for r in streams:
                r.close()
            s.close()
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
