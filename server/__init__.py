"""Interfaces: the REST API, the learning-job runner, auth and the ``exogait`` CLI."""
