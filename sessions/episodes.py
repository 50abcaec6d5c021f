"""Episodes walked on request (``POST /episodes``): the spec and its metrics.

Who sees an episode: as for jobs (``patients.record_visible``): its maker, the patient's
clinician, an admin.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from sqlalchemy import select

from exogait.models.episode import EpisodeSpec
from exogait.sessions import patients, validate
from exogait.sessions.db import Database
from exogait.sessions.errors import Invalid
from exogait.sessions.stamp import science_stamp
from exogait.sessions.tables import Episode, User, utcnow


def create_episode(
    db: Database,
    actor: User,
    spec: EpisodeSpec,
    metrics: Mapping[str, Any],
    *,
    patient_id: int | None = None,
) -> Episode:
    """Store an episode's spec (k and t null for a fixed-step one) and its
    ``EpisodeResult.metrics()``."""
    validate.actor(actor)
    if not isinstance(spec, EpisodeSpec):
        raise Invalid(f"spec must be an EpisodeSpec, got {type(spec).__name__}")
    spec_dict = validate.json_object("spec", asdict(spec))
    if spec.fixed_step_m is not None:
        # The baseline has no k or t: null, not the defaults it walked without reading.
        spec_dict["k"] = spec_dict["t"] = None
    metrics_dict = validate.json_object("metrics", metrics)
    with db.write() as session:
        if patient_id is not None:
            patients.require(session, actor, patient_id)
        episode = Episode(
            owner_id=actor.id,
            patient_id=patient_id,
            spec=spec_dict,
            metrics=metrics_dict,
            stamp=science_stamp(),
            created_at=utcnow(),
        )
        session.add(episode)
    return episode


def get_episode(db: Database, actor: User, episode_id: int) -> Episode | None:
    """The episode if the actor may see it (``patients.record_visible``), else None."""
    return patients.get_record(db, actor, Episode, "episode_id", episode_id)


def list_episodes(
    db: Database,
    actor: User,
    *,
    patient_id: int | None = None,
    before_id: int | None = None,
    limit: int = 100,
) -> list[Episode]:
    """The newest episodes the actor may see, newest first, at most ``limit``; with
    ``before_id`` (the last id of the previous page), only older ones."""
    validate.actor(actor)
    query = (
        select(Episode)
        .where(patients.records_visible(actor, Episode))
        .order_by(Episode.id.desc())
        .limit(validate.limit(limit))
    )
    if before_id is not None:
        query = query.where(Episode.id < validate.identifier("before_id", before_id))
    if patient_id is not None:
        query = query.where(Episode.patient_id == validate.identifier("patient_id", patient_id))
    with db.read() as session:
        return list(session.scalars(query))
