"""How the API answers what it cannot take or cannot do: a 422 naming the field, a 413 for
a body over 1 MiB, a 500 logged once, a 503 while the database is away or once another
server serves it."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from serving import add_user, free_port, until

from exogait.models.learning import LearnSpec
from exogait.sessions import jobs as job_store
from exogait.sessions import users as user_store
from exogait.web.proxy import COOKIE

from .helpers import API, SMALL_JOB, make_patient
from .in_process import InProcess, in_process

BAD_REQUESTS = [
    ("post", "/episodes", {"knee_torque_nm": 0}, "knee_torque_nm"),
    ("post", "/jobs", {"patient_id": 1, "k0": 2, "t0": 0.1, "hip_torque_nm": -1}, "hip_torque_nm"),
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
    ("post", "/episodes", {"weights": {"w1": 1}}, "weights.w2"),  # all or none
    # w4, joint work, is the per-metre cost's: required there, refused with eq. (7)
    ("post", "/episodes", {"weights": {"w1": 1, "w2": 1, "w3": 1}}, "weights"),
    (
        "post",
        "/episodes",
        {"cost_form": "paper", "weights": {"w1": 1, "w2": 1, "w3": 1, "w4": 1}},
        "weights",
    ),
    (
        "post",
        "/jobs",
        {"patient_id": 1, "k0": 2, "t0": 0.1, "weights": {"w1": 1, "w2": 1, "w3": 1}},
        "weights",
    ),
    (
        "post",
        "/patients/{pid}/profiles",
        {"k": 1.5, "t": 0.1, "slope_deg": 5, "weights": {"w1": 1, "w2": 1, "w3": 1}},
        "",
    ),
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


def test_bad_input_is_422_naming_the_field(
    api: InProcess, caplog: pytest.LogCaptureFixture
) -> None:
    c = api.clients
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
    # (An error the app did not answer would have been raised here by the TestClient.)
    logged = [rec for rec in caplog.records if rec.levelno >= logging.ERROR]
    assert not logged, [rec.getMessage() for rec in logged]
    # An empty JSON object, as some clients send with every POST, says nothing: taken.
    r = c["alice"].post(f"{API}/patients/{pid}/restore", json={})
    assert r.status_code == 409 and r.json()["detail"] == f"patient {pid} is not deleted"


def test_a_database_outage_is_a_503_with_retry_after(
    own_postgres, caplog: pytest.LogCaptureFixture
) -> None:
    db_url = own_postgres.url.render_as_string(hide_password=False)
    token = add_user(db_url, "alice", "clinician")
    with in_process(db_url, {"alice": token}, live_port=0) as api:
        alice, anonymous = api.clients["alice"], api.clients["anonymous"]
        assert alice.get(f"{API}/patients").status_code == 200
        assert anonymous.get("/ready").json()["status"] == "ready"
        signed = api.client().post("/live/signin", data={"token": token})
        assert signed.status_code == 303
        browser = api.client(cookies={COOKIE: signed.cookies[COOKIE]})
        own_postgres.drop()  # the database goes away under the running server
        r = alice.get(f"{API}/patients")
        assert r.status_code == 503, r.text
        assert r.json() == {"detail": "the database is unavailable; try again later"}
        assert int(r.headers["Retry-After"]) > 0
        # A clinician's browser is told in words, on the sign-in page, not in JSON.
        for answer in (
            api.client().post("/live/signin", data={"token": token}),
            browser.get("/live/"),
        ):
            assert answer.status_code == 503 and int(answer.headers["Retry-After"]) > 0
            assert answer.headers["content-type"].startswith("text/html")
            assert "The database is unavailable; try again in a moment." in answer.text
        assert anonymous.get("/health").status_code == 200  # the server lives on
        # ... but is not ready: a load balancer sends its clinicians elsewhere.
        ready = anonymous.get("/ready")
        assert ready.status_code == 503 and "unavailable" in ready.json()["detail"]
        own_postgres.recreate()  # back, but empty: answering from it would be 500s
        ready = anonymous.get("/ready")
        assert ready.status_code == 503 and "holds no schema" in ready.json()["detail"], ready.text
        # Every route says so too (its table is missing), logged once, with no traceback.
        for _ in range(3):
            r = alice.get(f"{API}/patients")
            assert r.status_code == 503 and "holds no schema" in r.json()["detail"], r.text
            page = browser.get("/live/")  # the live view's too
            assert page.status_code == 503 and "holds no schema" in page.text, page.text
        said = [rec.getMessage() for rec in caplog.records]
        assert not [rec for rec in caplog.records if rec.exc_info], said
        assert sum("holds no schema" in message for message in said) == 1, said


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
    tmp_path, caplog: pytest.LogCaptureFixture
) -> None:
    """Its connections would write on into the vanished file (every write lost at the next
    start) and a new one would make an empty database in its place."""
    path = tmp_path / "gone.sqlite3"
    token = add_user(f"sqlite:///{path}", "alice", "clinician")
    with in_process(f"sqlite:///{path}", {"alice": token}) as api:
        client = api.clients["alice"]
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
        assert any("was deleted or replaced" in rec.getMessage() for rec in caplog.records)


def test_a_server_that_lost_its_lease_answers_503_and_is_not_ready(tmp_path) -> None:
    """Another server took the database (its lease lost): this one must not go on queueing
    jobs it can never run, nor say it is ready."""
    from exogait.sessions.launch import launch
    from exogait.sessions.queue import Stopped

    db_url = f"sqlite:///{tmp_path / 'lost.sqlite3'}"
    token = add_user(db_url, "alice", "clinician")
    with in_process(db_url, {"alice": token}, workers=1, live_port=0) as api:
        client = api.clients["alice"]
        patient = make_patient(client)
        signed = api.client().post("/live/signin", data={"token": token})
        assert signed.status_code == 303, signed.text
        cookie = f"{COOKIE}={signed.cookies[COOKIE]}"
        alice = user_store.authenticate(api.state.db, token)
        api.state.lease.on_lost("another server took this database")
        for method, path in (("get", "/patients"), ("post", "/jobs"), ("get", "/episodes")):
            r = client.request(method, f"{API}{path}", json={"patient_id": patient["id"],
                                                             **SMALL_JOB})  # fmt: skip
            assert r.status_code == 503, (path, r.text)
            assert "another server took this database" in r.json()["detail"]
        ready = client.get("/ready")
        assert ready.status_code == 503 and "restarted" in ready.json()["detail"]
        assert client.get("/health").status_code == 200  # alive, though not serving
        # The live view neither: its page, and a job started from a tab already open.
        page = api.client({"Cookie": cookie}).get("/live/")
        assert page.status_code == 503, page.text
        state = api.state
        with pytest.raises(Stopped):
            launch(state.db, state.jobs, alice, LearnSpec(), patient["id"])
        assert job_store.list_jobs(state.db, alice) == []  # none recorded
