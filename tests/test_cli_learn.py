"""``exogait learn``: a PI^2 learning job, its history as JSON or CSV, and Ctrl-C."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
from pathlib import Path

import pytest
from test_cli import EXOGAIT, exogait

from exogait.sessions.stamp import science_stamp


def learn_args(args: list[str]) -> list[str]:
    """``--k0 2 --t0 0.1`` (a start the job needs) with ``args`` given after, or instead."""
    base = {"--k0": "2", "--t0": "0.1"}
    for a, b in zip(args[::2], args[1::2], strict=True):
        base[a] = b
    return [x for kv in base.items() for x in kv]


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--rollouts", "1"], "--rollouts"),
        (["--lambda", "0"], "--lambda"),
        (["--sigma", "-0.1,0.1"], "--sigma"),
        (["--sigma", "0.1"], "--sigma"),
        (["--updates", "0"], "--updates"),
        (["--k0", "9"], "--k0"),
        (["--t0", "0.9"], "--t0"),
        (["--workers", "0"], "--workers"),
        (["--workers", "1000"], "--workers"),
        # The API's bounds (server/api/schemas.py), from models/limits.py:
        (["--updates", "51"], "--updates"),
        (["--rollouts", "11"], "--rollouts"),
        (["--steps", "13"], "--steps"),
        (["--lambda", "11"], "--lambda"),
        (["--seed", str(2**31)], "--seed"),
        (["--seed", "-1"], "--seed"),
        (["--sigma", "1e9,1e9"], "--sigma"),
        (["--sigma", "nan,0.1"], "--sigma"),
        (["--sigma", "0,0"], "--sigma"),  # no exploration: nothing to learn from
        (["--weights", "0,0,0"], "--weights"),
        (["--knee-torque", "0"], "--knee-torque"),
        (["--hip-torque", "5000"], "--hip-torque"),
    ],
)
def test_learn_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    out = exogait("learn", *learn_args(args))  # no traceback: exogait() fails on one
    assert out.exit_code == 2, out.stderr
    assert out.stderr.startswith(f"error: {option}"), out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # Worded by the CLI, not by the request model that builds the spec (its words are the
        # API's): as the learning job, the terrain and the cost check them.
        (["--k0", "9"], "--k0 must be within the bounds [0.5, 3.0], got 9.0"),
        (["--t0", "-0.5"], "--t0 must be within the bounds [-0.4, 0.5], got -0.5"),
        (["--k0", "nan"], "--k0 must be finite, got nan"),
        (["--t0", "-inf"], "--t0 must be finite, got -inf"),
        (["--sigma", "0,0"], "--sigma must not be all zero (no exploration), got (0.0, 0.0)"),
        (["--slope", "25"], "--slope must be in [0, 20], got 25"),
        (["--weights", "1,1"], "--weights must be four numbers w1,w2,w3,w4 (three for eq. (7))"),
        (["--patient-height", "0.5"], "--patient-height must be in [1.4, 2.1], got 0.5"),
        # Two at fault: the first in the order the science checks them.
        (["--k0", "9", "--sigma", "0,0"], "--sigma must not be all zero"),
        (["--k0", "9", "--slope", "25"], "--k0 must be within the bounds"),
        (["--k0", "9", "--weights", "1,1"], "--weights must be four numbers"),
        (["--k0", "9", "--patient-mass", "400"], "--patient-mass must be in [35, 150]"),
        (["--weights", "1,1", "--patient-mass", "400"], "--weights must be four numbers"),
    ],
)
def test_learn_errors_are_worded_as_the_cli_words_them(args: list[str], message: str) -> None:
    out = exogait("learn", *learn_args(args))
    assert out.exit_code == 2 and out.stderr.startswith(f"error: {message}"), out.stderr


@pytest.mark.slow  # a real process, and a learning job until its first update
def test_an_interrupted_learn_says_how_far_it_got_and_writes_nothing(tmp_path: Path) -> None:
    """A real process: Ctrl-C reaches the command and its workers as a signal."""
    out = tmp_path / "history.csv"
    out.write_text("earlier history\n")
    proc = subprocess.Popen(
        [EXOGAIT, "learn", "--k0", "2", "--t0", "0.1", "--updates", "30", "--robust-runs", "1",
         "--certify-runs", "0", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    assert proc.stderr is not None
    assert proc.stderr.readline().startswith("update  0:")  # the job runs
    # How the command treats SIGINT (it once ran on to the end here, 1 run in about 10 of
    # the whole suite): a SIGINT the process ignores or blocks is inherited, not its doing.
    status = Path(f"/proc/{proc.pid}/status").read_text()
    fields = re.findall(r"^(SigBlk|SigIgn):\s*([0-9a-f]+)$", status, re.M)
    masks = {k: int(v, 16) for k, v in fields}
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C at a terminal: the workers get it too
    sigint = 1 << (signal.SIGINT - 1)
    inherited = {k: bool(v & sigint) for k, v in masks.items()}
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=30)
        raise AssertionError(f"Ctrl-C did not stop it; SIGINT {inherited}:\n{err}") from None
    assert proc.returncode == 130 and "Traceback" not in err, (inherited, err)
    assert re.search(
        r"interrupted: after \d+ evaluated update\(s\), no result; .* not written", err
    )
    assert out.read_text() == "earlier history\n" and len(list(tmp_path.iterdir())) == 1


def test_learn_small_job_json_and_csv(tmp_path: Path) -> None:
    csv_path = tmp_path / "history.csv"
    out = exogait(
        "learn",
        "--k0",
        "2",
        "--t0",
        "0.1",
        "--slope",
        "6",
        "--steps",
        "2",
        "--rollouts",
        "2",
        "--updates",
        "1",
        "--robust-runs",
        "2",
        "--certify-runs",
        "2",
        "--workers",
        "1",
        "--json",
        "--out",
        str(csv_path),
    )
    assert out.exit_code == 0, out.stderr
    data = json.loads(out.stdout)
    assert len(data["history"]) == 2 and data["stop_reason"] in {"update limit", "converged"}
    assert all(u["evaluation"]["runs"] == 2 for u in data["history"])
    # the result: the first candidate certified (2 perturbed 10-step runs) that passed
    cert = data["certification"]
    assert cert is not None and cert["runs"] == 2 and cert["n_steps"] == 10
    assert {"walked", "runs", "interval", "passed", "update"} <= set(cert)
    assert cert in data["certifications"] and data["result_update"] == cert["update"]
    best = data["history"][data["result_update"]]
    assert data["theta"] == best["theta"]
    assert data["stamp"] == science_stamp()
    lines = csv_path.read_text().strip().splitlines()
    assert lines[0].startswith("update,k,t,cost") and len(lines) == 3


def test_learn_checks_out_before_the_job(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    job = ["--k0", "2", "--t0", "0.1", "--steps", "1", "--rollouts", "2", "--updates", "1"]
    for bad, named in (
        (Path("/nonexistent/dir/h.csv"), "/nonexistent/dir"),
        (afile / "h.csv", str(afile)),
        (tmp_path, str(tmp_path)),
    ):
        out = exogait("learn", *job, "--workers", "1", "--out", str(bad))
        assert out.exit_code == 2
        # One line and nothing else: no "update 0: ..." progress, so the job never started.
        assert out.stderr.startswith("error: --out: cannot write"), out.stderr
        assert named in out.stderr and len(out.stderr.strip().splitlines()) == 1
        assert out.stdout == ""
