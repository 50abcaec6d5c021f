"""``/api/v1/episodes``: an episode walked on the server's workers, stored, listed and read
back; another clinician's not found."""

from __future__ import annotations

import pytest

from exogait.models.episode import EpisodeSpec, run_episode
from exogait.sessions.stamp import science_stamp

from .helpers import API, make_patient
from .in_process import InProcess


@pytest.mark.slow
def test_episode(api: InProcess) -> None:
    c = api.clients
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
    assert r.json()["peak_torque_nm"] == here.effort.peak_torque_nm
    assert r.json()["speed_m_s"] == here.speed_m_s > 0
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


def test_an_episode_walks_the_devices_motor_limits(api: InProcess) -> None:
    """A 60 N m knee gives 60 (the default device's knee peaks near 190), and the stored
    spec says which device walked."""
    c = api.clients
    r = c["alice"].post(f"{API}/episodes", json={"n_steps": 2, "knee_torque_nm": 60})
    assert r.json()["peak_torque_nm"]["knee"] == pytest.approx(60.0, rel=0.01)
    stored = c["alice"].get(f"{API}/episodes/{r.json()['id']}").json()
    assert stored["spec"]["exoskeleton"]["knee_torque_nm"] == 60
