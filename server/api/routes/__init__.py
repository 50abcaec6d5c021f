"""The API's routers, one per noun (``health``'s routes need no token; every other's are
under ``/api/v1``, ``deps.api_router``)."""

from __future__ import annotations

from fastapi import APIRouter

from exogait.server.api.routes import (
    audit,
    certifications,
    episodes,
    health,
    job_events,
    jobs,
    patients,
    profiles,
)

ROUTERS: tuple[APIRouter, ...] = (
    health.router,
    patients.router,
    profiles.router,
    episodes.router,
    certifications.router,
    audit.router,
    jobs.router,
    job_events.router,
)
"""Every router of the API, in the order the app includes them (and OpenAPI lists them)."""
