"""``exogait certify``: a gait's certification as JSON or a line, the same as walked here; bad
input one line and exit code 2; Ctrl-C says how far it got."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from test_cli import EXOGAIT, exogait, exogait_main, strict_json

from exogait.models.certification import CertificationCheck, certify
from exogait.models.episode import EpisodeSpec, run_episode
from exogait.models.patient import Exoskeleton, Patient
from exogait.models.perturbation import Perturbation
from exogait.sessions.stamp import science_stamp


def test_certify_json_is_the_certification_walked_here() -> None:
    args = ("--slope", "6", "--steps", "2", "--runs", "3", "--seed", "2", "--k", "1.6")
    perturbation = ("--crutch-sd", "0.005", "--friction-min", "0.8", "--mass-error", "0.05")
    device = ("--patient-mass", "70", "--knee-torque", "150")
    out = exogait("certify", *args, *perturbation, *device, "--workers", "2", "--json")
    assert out.exit_code == 0, out.stderr
    data = strict_json(out.stdout)
    base = EpisodeSpec(k=1.6, slope_deg=6.0, n_steps=2, patient=Patient(mass_kg=70.0),
                       exoskeleton=Exoskeleton(knee_torque_nm=150.0))  # fmt: skip
    check = CertificationCheck(
        base, runs=3, first_seed=2,
        perturbation=Perturbation(crutch_sd_m=0.005, friction_range=(0.8, 0.9), mass_error=0.05),
    )  # fmt: skip
    here = certify(check, lambda specs: [run_episode(s) for s in specs])
    assert data == {**here.as_dict(), "stamp": science_stamp()}
    assert set(data) >= {"walked", "runs", "interval", "perturbation", "seeds", "k", "t"}
    assert out.stderr == ""  # no progress lines with --json


def test_certify_says_it_in_a_line_and_its_progress_on_stderr() -> None:
    out = exogait("certify", "--slope", "12", "--steps", "1", "--runs", "2", "--workers", "1")
    assert out.exit_code == 0, out.stderr
    first, second = out.stdout.strip().splitlines()
    assert first.startswith("[k, t] = [1.53, 0.07] on 12 deg, 75 kg / 1.75 m: ")
    assert " of 2 walked 1 of 1, 95 % interval " in first
    assert second.startswith(
        "perturbed by crutch jitter 0.01 m SD, slope error +-2 deg, friction 0.7-0.9, "
        "mass +-10 %; seeds 0-1; "
    )
    assert out.stderr == "walked 2 of 2 runs\n"  # a line per batch of 4 runs per worker


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--slope", "-1"], "--slope must be in [0, 20], got -1"),
        (["--slope", "25"], "--slope must be in [0, 20], got 25"),
        (["--k", "9"], "--k must be in [0.5, 3.0], got 9.0"),
        (["--steps", "13"], "--steps must be in [1, 12], got 13"),
        (["--runs", "0"], "--runs must be in [1, 100], got 0"),
        (["--runs", "101"], "--runs must be in [1, 100], got 101"),
        (["--seed", "-1"], "--seed must be in [0, 2147483647], got -1"),
        (["--seed", str(2**31 - 2), "--runs", "3"], "--seed must be in [0, 2147483645] for 3 runs"),
        (["--crutch-sd", "-0.01"], "--crutch-sd must be >= 0, got -0.01"),
        (["--crutch-sd", "0.1"], "--crutch-sd must be in [0, 0.05], got 0.1"),
        (["--slope-error", "-1"], "--slope-error must be >= 0, got -1"),
        (["--slope-error", "6"], "--slope-error must be in [0, 5], got 6"),
        (["--friction-min", "0"], "--friction-min must be in [0.1, 2.0], got 0.0"),
        (["--friction-max", "-1"], "--friction-max must be in [0.1, 2.0], got -1.0"),
        (["--friction-min", "0.9", "--friction-max", "0.7"],
         "--friction-min/--friction-max must run from the lowest to the highest, got 0.9 > 0.7"),
        (["--mass-error", "0.5"], "--mass-error must be in [0, 0.5), got 0.5"),
        (["--mass-error", "-0.1"], "--mass-error must be >= 0, got -0.1"),
        (["--patient-mass", "145"], "--mass-error must keep the patient's 145 kg within [35, 150]"),
        (["--patient-mass", "400"], "--patient-mass must be in [35, 150], got 400"),
        (["--knee-torque", "0"], "--knee-torque must be in [10, 1000], got 0"),
        (["--workers", "0"], "--workers must be in [1, "),
        (["--crutch-sd", "0", "--slope-error", "0", "--friction-min", "0.9", "--mass-error", "0"],
         "the perturbation (--crutch-sd, --slope-error, --friction-min/-max, --mass-error) "
         "perturbs nothing: every run would walk the same episode"),
    ],
)  # fmt: skip
def test_certify_bad_input_is_one_line_exit_2(args: list[str], message: str) -> None:
    slope = [] if args[0] == "--slope" else ["--slope", "12"]
    out = exogait("certify", *slope, *args)  # no traceback: exogait() fails on one that escaped
    assert out.exit_code == 2, out.stdout
    assert out.stderr.startswith(f"error: {message}"), out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_a_certification_names_its_slope(monkeypatch: pytest.MonkeyPatch) -> None:
    out = exogait_main("certify", "--runs", "3", monkeypatch=monkeypatch)
    assert out.returncode == 2 and out.stderr == (
        "error: Missing option '--slope'. (see exogait certify --help)\n"
    )


@pytest.mark.slow  # a real process, walking until it is stopped
def test_an_interrupted_certify_says_how_far_it_got() -> None:
    proc = subprocess.Popen(
        [EXOGAIT, "certify", "--slope", "12", "--runs", "100", "--workers", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    assert proc.stderr is not None
    assert proc.stderr.readline() == "walked 4 of 100 runs\n"  # it walks
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C at a terminal
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
        raise AssertionError("Ctrl-C did not stop it") from None
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "interrupted: after 4 of 100 runs, no certification" in err and out == ""
