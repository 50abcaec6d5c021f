"""``/api/v1/certifications``: a gait certified on the job runner's workers, X of R perturbed
episodes walking all N steps with a Wilson 95 % interval (``models/certification.py``)."""

from __future__ import annotations

import re
import time

from fastapi.exceptions import RequestValidationError
from starlette.concurrency import run_in_threadpool

from exogait.models.certification import BATCH_PER_WORKER, Certification, certify
from exogait.models.patient import Patient as Body
from exogait.server.api import schemas
from exogait.server.api.deps import StateDep, UserDep, api_router, require_patient, walk_refused
from exogait.sessions.requests import CERTIFICATION_FIELD_OF, certification_check
from exogait.sessions.stamp import science_stamp

router = api_router()

CERTIFICATION_TIMEOUT_S = 300.0
"""Longest a certification may walk: 100 runs of 10 steps take about 65 s on two idle cores,
twice that beside a learning job. Past it, the walk stops after its batch in progress (503)."""


@router.post("/certifications")
async def post_certification(
    body: schemas.CertificationRequest, st: StateDep, user: UserDep
) -> schemas.CertificationOut:
    """Certify a gait: walk it in ``runs`` perturbed episodes (default 100 of 10 steps: crutch
    placement 1 cm SD, slope +-2 degrees, friction 0.7-0.9, patient mass +-10 %) and count
    those that walked all the steps, with a Wilson 95 % interval. ``patient_id`` walks one of
    your patients' bodies (default: 75 kg, 1.75 m). Nothing is stored. 503 if it walked longer
    than 300 s (try fewer runs)."""
    patient = Body()
    if body.patient_id is not None:
        patient = (await run_in_threadpool(require_patient, st, user, body.patient_id)).body()
    try:
        check = certification_check(body, patient)
    except ValueError as exc:  # what only the science knows: the seeds' end, this patient
        named = re.match(r"^(\w+)", str(exc))
        field = CERTIFICATION_FIELD_OF.get(named.group(1) if named else "", "")
        raise RequestValidationError([{
            "loc": ("body", *field.split(".")) if field else ("body",),
            "msg": str(exc),
            "type": "value_error",
        }]) from None  # fmt: skip
    deadline = time.monotonic() + CERTIFICATION_TIMEOUT_S

    def in_time(walked: int, runs: int) -> None:
        # asyncio cannot stop a thread: the walk itself stops between its batches.
        if walked < runs and time.monotonic() > deadline:
            raise TimeoutError

    with walk_refused(f"the certification took over {CERTIFICATION_TIMEOUT_S:g} s; try fewer runs"):
        cert: Certification = await run_in_threadpool(
            certify,
            check,
            st.jobs.walk,
            batch=BATCH_PER_WORKER * st.jobs.workers,
            progress=in_time,
        )
    return schemas.CertificationOut.model_validate({**cert.as_dict(), "stamp": science_stamp()})
