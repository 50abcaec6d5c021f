"""``/api/v1/certifications``: a gait certified on the server's workers, the same as here;
bad input a 422 naming the field, what only the science knows too."""

from __future__ import annotations

import pytest

from exogait.models.certification import BATCH_PER_WORKER, CertificationCheck, certify
from exogait.models.episode import EpisodeSpec, run_episode
from exogait.models.patient import Patient
from exogait.models.perturbation import Perturbation
from exogait.server.api.routes import certifications
from exogait.sessions.stamp import science_stamp

from .helpers import API, make_patient
from .in_process import InProcess


def test_a_certification_walks_on_the_servers_workers_as_here(api: InProcess) -> None:
    c = api.clients
    p = make_patient(c["alice"])
    body = {
        "patient_id": p["id"],
        "k": 1.6,
        "slope_deg": 6,
        "n_steps": 2,
        "runs": 3,
        "seed": 5,
        "perturbation": {"slope_error_deg": 1.0, "friction_range": [0.8, 0.9]},
    }
    r = c["alice"].post(f"{API}/certifications", json=body)
    assert r.status_code == 200, r.text
    perturbation = Perturbation(slope_error_deg=1.0, friction_range=(0.8, 0.9))
    base = EpisodeSpec(k=1.6, slope_deg=6.0, n_steps=2, patient=Patient(75.0, 1.75))
    check = CertificationCheck(base, runs=3, perturbation=perturbation, first_seed=5)
    here = certify(check, lambda specs: [run_episode(s) for s in specs])
    assert r.json() == {**here.as_dict(), "stamp": science_stamp()}
    assert r.json()["seeds"] == {"first": 5, "last": 7} and r.json()["t"] == 0.07
    assert c["bob"].post(f"{API}/certifications", json=body).status_code == 404
    schema = c["anonymous"].get("/openapi.json").json()
    answer = schema["paths"]["/api/v1/certifications"]["post"]["responses"]["200"]
    assert answer["content"]["application/json"]["schema"]["$ref"].endswith("/CertificationOut")


BAD = [
    ({}, "slope_deg", "Field required"),  # a certification names its slope
    ({"slope_deg": 12, "runs": 0}, "runs", "greater than or equal to 1"),
    ({"slope_deg": 12, "runs": 101}, "runs", "less than or equal to 100"),
    ({"slope_deg": 12, "perturbation": {"crutch_sd_m": -0.01}}, "perturbation.crutch_sd_m", ""),
    ({"slope_deg": 12, "perturbation": {"friction_range": [0, 0.9]}},
     "perturbation.friction_range.0", ""),
    ({"slope_deg": 12, "perturbation": {"friction_range": [0.9, 0.7]}},
     "perturbation.friction_range", "the lowest friction first"),
    ({"slope_deg": 12, "perturbation": {"mass_error": 0.5}}, "perturbation.mass_error", ""),
    ({"slope_deg": 12, "perturbation": {"slope_error_deg": 9}},
     "perturbation.slope_error_deg", ""),
    ({"slope_deg": 12, "fixed_step_m": 0.1}, "fixed_step_m", "Extra inputs"),
    # What only the science knows: the seeds past the last, a perturbation of nothing.
    ({"slope_deg": 12, "runs": 3, "seed": 2**31 - 2}, "seed", "first_seed must be in"),
    ({"slope_deg": 12, "perturbation": {"crutch_sd_m": 0, "slope_error_deg": 0,
                                        "friction_range": None, "mass_error": 0}},
     "perturbation", "perturbation perturbs nothing"),
]  # fmt: skip


def test_bad_input_is_422_naming_the_field(api: InProcess) -> None:
    for body, field, says in BAD:
        r = api.clients["alice"].post(f"{API}/certifications", json=body)
        assert r.status_code == 422, (body, r.text)
        errors = r.json()["detail"]
        assert [e["field"] for e in errors] == [field], (body, errors)
        assert says in errors[0]["message"], (body, errors)


def test_a_mass_error_beyond_this_patients_range_is_422(api: InProcess) -> None:
    c = api.clients["alice"]
    r = c.post(f"{API}/patients", json={"code": "H1", "mass_kg": 145, "height_m": 1.8})
    body = {"patient_id": r.json()["id"], "slope_deg": 12}
    r = c.post(f"{API}/certifications", json=body)
    assert r.status_code == 422, r.text
    (error,) = r.json()["detail"]
    assert error["field"] == "perturbation.mass_error"
    assert error["message"].startswith("mass_error must keep the patient's 145 kg within")


def test_a_certification_past_its_time_stops_after_its_batch_and_is_503(
    api: InProcess, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(certifications, "CERTIFICATION_TIMEOUT_S", 0.0)
    batch = BATCH_PER_WORKER * api.state.jobs.workers
    body = {"slope_deg": 6, "n_steps": 1, "runs": batch + 1}  # a second batch: never walked
    r = api.clients["alice"].post(f"{API}/certifications", json=body)
    assert r.status_code == 503, r.text
    assert r.json()["detail"] == "the certification took over 0 s; try fewer runs"
