"""The REST API (FastAPI) under ``/api/v1``: patients, profiles, episodes, learning jobs.

Everything but ``/health`` and ``/ready`` and the live view needs ``Authorization: Bearer
<token>``; the live view (``/live/``, ``exogait.web.proxy``) signs in with the same token,
kept in a cookie. A clinician sees only their own patients, profiles, jobs and episodes
(another's answer 404); an admin sees all.
Simulation never runs on the event loop: episodes (a profile's gait cycle too) and learning
jobs run on the shared ``JobQueue``'s worker processes, episodes with a time limit. Storage
errors map to 404 / 409 / 422, a database that cannot be reached to 503 with ``Retry-After``;
anything unexpected is logged and answered 500 with a short message, never a stack trace.

``exogait.server.app.create_app`` puts it together: ``deps`` (the app's state and what the
routes depend on), ``errors`` (exception handlers), ``middleware``, ``schemas`` (request and
response bodies) and ``routes`` (one router per noun).
"""
