"""The paper's claims (``exogait.server.reproduce.claims``): the verdicts are computed, so
changing the data changes them. Each test edits a copy of the quick run's tables."""

import copy

import pytest
from test_reproduce import quick_run

from exogait.server import reproduce as rp

pytestmark = pytest.mark.slow  # every test reads the session's quick run


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    return rp.read_tables(quick_run(tmp_path_factory)["out"])


def claim(tables, name: str) -> rp.Verdict:
    return next(v for v in rp.verdicts(tables) if v.claim == name)


def test_claim_1_convergence_follows_final_stability(tables) -> None:
    t = copy.deepcopy(tables)
    for r in t["table2"]:
        r["learned_stable_steps"] = r["n_steps"]
        r["updates_to_converge"] = "3"
    assert claim(t, "1").verdict == "holds"
    t["table2"][2]["learned_stable_steps"] = "0"
    v = claim(t, "1")
    assert v.verdict == "differs" and "case 3" in v.reason
    t["table2"][2]["learned_stable_steps"] = t["table2"][2]["n_steps"]
    t["table2"][0]["updates_to_converge"] = "21"
    assert claim(t, "1").verdict == "differs"


def test_claim_1b_load_falls_only_for_starts_that_walk(tables) -> None:
    t = copy.deepcopy(tables)
    for r in t["table2"]:
        r["first_stable_steps"] = r["n_steps"]
        r["first_crutch_load_n"] = "660"
        r["learned_crutch_load_n"] = "360"
    assert claim(t, "1b").verdict == "holds"
    t["table2"][1]["learned_crutch_load_n"] = "700"
    assert claim(t, "1b").verdict == "differs"
    for r in t["table2"]:
        r["first_stable_steps"] = "0"
    assert claim(t, "1b").verdict == "differs"


def set_fixed(t, load: float, m: int | None = None) -> None:
    for r in t["fig7"]:
        if r["kind"] == "fixed":
            r["crutch_load_n"] = str(load)
            r["stable_steps"] = r["n_steps"] if m is None else str(m)


def test_claim_2_learned_beats_every_stable_fixed_step(tables) -> None:
    t = copy.deepcopy(tables)
    learned = next(r for r in t["fig7"] if r["kind"] == "learned")
    learned["stable_steps"] = learned["n_steps"]
    learned["crutch_load_n"] = "300"
    set_fixed(t, 550.0)
    assert claim(t, "2").verdict == "holds"
    set_fixed(t, 250.0)
    assert claim(t, "2").verdict == "differs"
    set_fixed(t, 250.0, m=2)  # cheaper fixed steps that fall do not count
    assert claim(t, "2").verdict == "holds"
    learned["stable_steps"] = "3"
    assert claim(t, "2").verdict == "differs"


def test_claim_2b_follows_the_015_step(tables) -> None:
    t = copy.deepcopy(tables)
    row = next(r for r in t["fig7"] if r["label"] == "fixed 0.15 m")
    row["stable_steps"] = "2"
    assert claim(t, "2b").verdict == "holds"
    row["stable_steps"] = row["n_steps"]
    assert claim(t, "2b").verdict == "differs"


def test_claim_3_load_rises_with_slope(tables) -> None:
    t = copy.deepcopy(tables)
    for r, load in zip(t["table3"], ("283.4", "325.2", "408.7"), strict=True):
        r["crutch_load_n"] = load
    assert claim(t, "3").verdict == "holds"
    t["table3"][1]["crutch_load_n"] = "500"
    assert claim(t, "3").verdict == "differs"
    t["table3"][1]["crutch_load_n"] = "325.2"
    t["table3"][2]["crutch_load_n"] = ""  # no stable step on 18 degrees
    v = claim(t, "3")
    assert v.verdict == "differs" and "18" in v.reason


def test_claim_4_step_length_against_the_papers(tables) -> None:
    t = copy.deepcopy(tables)
    for r in t["table2"]:
        r["learned_stable_steps"] = r["n_steps"]
        r["learned_g_m"] = "0.15"
    assert claim(t, "4").verdict == "holds"
    t["table2"][3]["learned_g_m"] = "0.06"
    v = claim(t, "4")
    assert v.verdict == "differs" and "1 of 4" in v.reason
    t["table2"][3]["learned_stable_steps"] = "0"  # a gait that falls is not an optimum
    assert claim(t, "4").verdict == "holds"
