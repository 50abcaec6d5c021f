"""``exogait episode``: one episode by physics, and ``--runs`` under crutch jitter."""

from __future__ import annotations

import re

import pytest
from test_cli import exogait, strict_json

from exogait.sessions.stamp import science_stamp


def test_episode_table_and_json() -> None:
    out = exogait("episode", "--slope", "6", "--steps", "2")
    assert out.exit_code == 0, out.stderr
    assert "stable steps m = 2/2" in out.stdout
    assert re.search(r"^speed 0\.0\d\d m/s   peak torque hip \d+ / knee \d+ N m", out.stdout, re.M)
    out = exogait("episode", "--slope", "6", "--steps", "2", "--json", "--fixed-step", "0.12")
    data = strict_json(out.stdout)
    assert data["m"] == 2 and data["steps"][0]["g_m"] == pytest.approx(0.12)
    assert data["speed_m_s"] > 0 and set(data["rms_torque_nm"]) == {"hip", "knee"}
    assert 0 < data["peak_torque_nm"]["knee"] <= 200 and data["crutch_impulse_bw_s_per_m"] > 0
    assert data["stamp"] == science_stamp()


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--slope", "25"], "--slope"),
        (["--slope", "-1"], "--slope"),
        (["--k", "nan"], "--k"),
        (["--t", "inf"], "--t"),
        (["--steps", "0"], "--steps"),
        (["--patient-mass", "400"], "--patient-mass"),
        (["--patient-height", "0.5"], "--patient-height"),
        (["--knee-torque", "0"], "--knee-torque"),
        (["--hip-torque", "-5"], "--hip-torque"),
        (["--hip-torque", "nan"], "--hip-torque"),
        (["--weights", "1,1"], "--weights"),
        (["--weights", "-1,1,1"], "--weights"),
        (["--weights", "101,1,1"], "--weights"),
        # The API's bounds (server/api/schemas.py), from models/limits.py and pi2.py:
        (["--steps", "100000"], "--steps"),
        (["--steps", "13"], "--steps"),
        (["--fixed-step", "5"], "--fixed-step"),
        (["--fixed-step", "0"], "--fixed-step"),
        (["--fixed-step", "-0.1"], "--fixed-step"),
        (["--k", "9"], "--k"),
        (["--k", "0.4"], "--k"),
        (["--t", "0.6"], "--t"),
        (["--crutch-jitter", "1000"], "--crutch-jitter"),
        (["--crutch-jitter", "0.001", "--seed", "-1"], "--seed"),
        (["--crutch-jitter", "0.001", "--seed", str(2**31)], "--seed"),
        # Options that would change nothing:
        (["--with-motion"], "--with-motion"),
        (["--fixed-step", "0.12", "--k", "1.53"], "--k"),
        (["--fixed-step", "0.12", "--t", "0.13"], "--t"),
        (["--seed", "3"], "--seed"),
        (["--seed", "3", "--crutch-jitter", "0"], "--seed"),
        (["--runs", "3"], "--runs"),
        (["--runs", "1"], "--runs"),  # given, it would change nothing either
        (["--runs", "0", "--crutch-jitter", "0.002"], "--runs"),
        (["--runs", "101", "--crutch-jitter", "0.002"], "--runs"),
        (["--workers", "1"], "--workers"),
        (["--runs", "2", "--crutch-jitter", "0.002", "--workers", "0"], "--workers"),
        (["--runs", "2", "--crutch-jitter", "0.002", "--json", "--with-motion"], "--with-motion"),
        (["--runs", "2", "--crutch-jitter", "0.002", "--seed", str(2**31 - 1)], "--seed"),
    ],
)
def test_episode_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    out = exogait("episode", *args)  # no traceback: exogait() fails on an exception that escaped
    assert out.exit_code == 2
    assert out.stderr.startswith(f"error: {option}")
    assert len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # Worded by the CLI, not by the request model that builds the spec (its words are the
        # API's): the slope as the terrain checks it, the weights as the cost does.
        (["--slope", "25"], "--slope must be in [0, 20], got 25"),
        (["--slope", "nan"], "--slope must be finite, got nan"),
        (["--weights", "0,0,0,0"], "--weights w1, w2, w3, w4 must not all be zero"),
        (["--weights", "101,1,1,1"], "--weights: w1 must be in [0, 100], got 101"),
        (["--weights", "1,1,1,-1"], "--weights: w4 must be in [0, 100], got -1"),
        (["--weights", "1,1,1"], "--weights: the per-metre cost takes four weights w1,w2,w3,w4"),
        (["--cost", "paper", "--weights", "1,1,1,1"], "--weights: w4 (joint work) is a term"),
        (["--cost", "eq7"], "--cost must be one of per_metre, normalised, paper, got 'eq7'"),
        (["--steps", "20"], "--steps must be in [1, 12], got 20"),  # the live view's 20: no
        # Two at fault: the first in the order the science checks them.
        (["--slope", "25", "--weights", "1,1"], "--weights must be four numbers w1,w2,w3,w4"),
        (["--weights", "1,1", "--patient-mass", "400"], "--patient-mass must be in [35, 150]"),
    ],
)
def test_episode_errors_are_worded_as_the_cli_words_them(args: list[str], message: str) -> None:
    out = exogait("episode", *args)
    assert out.exit_code == 2 and out.stderr.startswith(f"error: {message}"), out.stderr


def test_a_json_episode_never_holds_nan_or_infinity() -> None:
    # A real episode that falls in its first step has no stable step to average over.
    out = exogait("episode", "--k", "1.23", "--t", "-0.2", "--steps", "2", "--json")
    assert out.exit_code == 0, out.stderr
    data = strict_json(out.stdout)
    assert data["m"] == 0 and data["mean_crutch_load_n"] is None


def test_episode_options_that_change_something_are_taken() -> None:
    out = exogait("episode", "--steps", "1", "--json", "--with-motion")
    assert out.exit_code == 0, out.stderr
    motion = strict_json(out.stdout)["motion"]
    assert len(motion["t"]) == len(motion["qpos"]) > 10
    # The seed changes the jittered crutch placements, hence the episode.
    walks = [
        strict_json(
            exogait(
                "episode", "--steps", "1", "--json", "--crutch-jitter", "0.01", "--seed", seed
            ).stdout
        )
        for seed in ("1", "2")
    ]
    assert walks[0]["steps"][0]["crutch_load_n"] != walks[1]["steps"][0]["crutch_load_n"]
    out = exogait("episode", "--steps", "1", "--fixed-step", "0.6", "--json")  # the bound itself
    assert out.exit_code == 0, out.stderr


@pytest.mark.slow  # nine episodes of six steps
def test_episode_runs_walk_the_gait_once_per_jitter_seed_and_count_the_whole_walks() -> None:
    """``--runs`` is the single episode of each seed, walked on two workers; the count is of
    the runs that walked all N steps. (This gait, [1.53, 0.14] on 12 degrees, a 0.16 m step,
    sits at the edge of a fall: with 2 mm of jitter some of these seeds fall, some walk.)"""
    gait = ("--k", "1.53", "--t", "0.14", "--steps", "6", "--crutch-jitter", "0.002")
    out = exogait("episode", *gait, "--runs", "3", "--seed", "3", "--workers", "2", "--json")
    assert out.exit_code == 0, out.stderr
    data = strict_json(out.stdout)
    assert [r["seed"] for r in data["runs"]] == [3, 4, 5] and data["n_runs"] == 3
    assert data["crutch_jitter_m"] == 0.002
    for r in data["runs"]:
        single = strict_json(exogait("episode", *gait, "--seed", str(r["seed"]), "--json").stdout)
        assert {k: v for k, v in r.items() if k != "seed"} == {
            k: v for k, v in single.items() if k != "stamp"
        }
    walked = sum(r["m"] == 6 for r in data["runs"])
    assert 0 < walked < 3  # some fall, some walk: the count is not all or nothing
    assert data["walked_all_steps"] == walked
    table = exogait("episode", *gait, "--runs", "3", "--seed", "3")
    assert table.exit_code == 0, table.stderr
    lines = table.stdout.strip().splitlines()
    assert [line.split()[:2] for line in lines[1:4]] == [
        [str(r["seed"]), f"{r['m']}/6"] for r in data["runs"]
    ]
    assert lines[-1] == (
        f"walked all 6 steps in {walked} of 3 runs (crutch jitter 0.002 m SD, seeds 3-5)"
    )


def test_the_devices_torque_limits_are_walked() -> None:
    """A 60 N m knee motor: the episode's knee peak is 60, not the default device's 190."""
    out = exogait("episode", "--steps", "2", "--knee-torque", "60", "--json")
    data = strict_json(out.stdout)
    assert data["peak_torque_nm"]["knee"] == pytest.approx(60.0, rel=0.01)
