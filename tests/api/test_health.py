"""``/health``, ``/ready`` and the API's own description (``/docs``, ``/openapi.json``):
no token needed."""

from __future__ import annotations

from typing import get_args

from exogait.server.api import schemas
from exogait.sessions.tables import AUDIT_ENTITIES, JOB_STATUSES

from .in_process import InProcess


def test_health_and_docs_need_no_token(api: InProcess) -> None:
    c = api.clients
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
