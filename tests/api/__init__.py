"""The REST API's tests, one file per router (``exogait.server.api.routes``), in process
(``conftest.api``); ``test_serve_process.py`` runs `exogait serve` for what needs a process."""
