"""``/api/v1/patients/{id}/profiles`` and ``/api/v1/profiles/{id}/trajectory``: versions,
the active one, a gait cycle exported (and logged in the audit log, ``/api/v1/audit``) or
refused when its gait falls."""

from __future__ import annotations

import pytest

from exogait.models.episode import EpisodeSpec
from exogait.models.patient import Patient
from exogait.models.trajectory import gait_cycle
from exogait.sessions.stamp import science_stamp

from .helpers import API, make_patient
from .in_process import InProcess


@pytest.mark.slow
def test_profiles_are_versioned_and_trajectory(api: InProcess) -> None:
    c = api.clients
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


def test_a_gait_that_falls_within_its_cycle_is_not_exported(api: InProcess) -> None:
    c = api.clients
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
