"""``/api/v1/patients``: who sees which patient, made, changed, deleted and restored, and
the learning jobs that stop with a deleted patient."""

from __future__ import annotations

import subprocess

import pytest
from serving import EXOGAIT

from .helpers import API, SMALL_JOB, make_patient, wait_for
from .in_process import InProcess


def test_an_admin_makes_and_hands_over_patients_for_clinicians(api: InProcess) -> None:
    c = api.clients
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


def test_auth(api: InProcess, migrated_db_url: str) -> None:
    c = api.clients
    assert c["anonymous"].get(f"{API}/patients").status_code == 401
    bad = c["anonymous"].get(f"{API}/patients", headers={"Authorization": "Bearer nope"})
    assert bad.status_code == 401
    p = make_patient(c["alice"])
    assert c["alice"].get(f"{API}/patients/{p['id']}").status_code == 200
    assert c["bob"].get(f"{API}/patients/{p['id']}").status_code == 404  # not 403
    assert c["bob"].get(f"{API}/patients").json() == []
    assert [x["id"] for x in c["root"].get(f"{API}/patients").json()] == [p["id"]]
    subprocess.run(
        [EXOGAIT, "users", "revoke", "bob", "--db", migrated_db_url], check=True, timeout=60
    )
    assert c["bob"].get(f"{API}/patients").status_code == 401


def test_patient_crud_and_soft_delete(api: InProcess) -> None:
    c = api.clients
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


def test_patients_list_pages(api: InProcess) -> None:
    c = api.clients
    ids = [make_patient(c["alice"], code=f"PG-{i}")["id"] for i in range(3)]
    mine = [p["id"] for p in c["alice"].get(f"{API}/patients").json()]
    assert mine[-3:] == ids
    page = c["alice"].get(f"{API}/patients", params={"limit": 2, "after_id": ids[0]}).json()
    assert [p["id"] for p in page] == ids[1:]
    assert c["alice"].get(f"{API}/patients", params={"after_id": ids[2]}).json() == []


@pytest.mark.slow
def test_deleting_a_patient_stops_its_learning_jobs(api: InProcess) -> None:
    c = api.clients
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
