"""Episodes walked by MuJoCo physics: the documented good gait, absurd gaits, loads, patients.

Every outcome here comes from the simulation; nothing is scripted. The "good gait" is the
one the README documents, [k, t] = [1.53, 0.07]: the paper's k, and of t in 2 cm steps from
0.05 to 0.13 m the one whose episodes walk 10 of 10 for five patients (55-100 kg) on 0 and
12 degrees. The paper's own optimum [1.53, 0.13] takes a step too long for 12 degrees here.
"""

from functools import cache

import numpy as np
import pytest

from exogait.models.controller import Phase
from exogait.models.episode import EpisodeResult, EpisodeSpec, run_episode
from exogait.models.gait import DOCUMENTED_GAIT
from exogait.models.patient import Exoskeleton, Patient

GOOD_K, GOOD_T = DOCUMENTED_GAIT
ADULT = Patient()


@cache
def walk(
    slope: float,
    n: int = 10,
    k: float = GOOD_K,
    t: float = GOOD_T,
    fixed: float | None = None,
    patient: Patient = ADULT,
) -> EpisodeResult:
    spec = EpisodeSpec(k=k, t=t, slope_deg=slope, n_steps=n, fixed_step_m=fixed, patient=patient)
    return run_episode(spec)


@pytest.mark.parametrize("slope", [0.0, 6.0, 12.0])
@pytest.mark.parametrize("n", [6, 10])
def test_good_gait_walks_every_step(slope: float, n: int) -> None:
    result = walk(slope, n)
    assert result.m == n, result.fall
    assert result.fall is None
    assert all(st.stable for st in result.steps)
    assert result.cost < 1.0  # completed: at most w2 + w3 in the normalised form


@pytest.mark.parametrize("slope", [0.0, 6.0, 12.0])
def test_swing_foot_clears_the_ground_mid_swing(slope: float) -> None:
    result = walk(slope)
    assert [st.swing_ground_contact_s for st in result.steps] == [0.0] * 10


@pytest.mark.parametrize("slope", [0.0, 6.0, 12.0])
def test_trunk_advances_by_about_n_times_g(slope: float) -> None:
    result = walk(slope)
    g = np.mean([st.g_m for st in result.steps])
    assert 0.78 < np.mean([st.z_com_m for st in result.steps]) < 0.88  # m, README
    # Each landing foot rolls about 2 cm past its goal on flat ground and the rear ankle moves
    # about 3 cm forward as its heel rises (docs/simulation.md), so the trunk advances up to a
    # fifth more than N g there; uphill the landings fall short: 0.94 N g on 12 degrees.
    assert 0.9 * 10 * g <= result.trunk_advance_m <= 1.25 * 10 * g, (result.trunk_advance_m, g)
    # eq. (1) really used the CoM height measured at each swing start
    for st in result.steps:
        assert st.g_m == pytest.approx(GOOD_K / (100 * st.z_com_m) + GOOD_T, abs=1e-12)
        assert st.h_m == pytest.approx(st.g_m * np.tan(np.radians(slope)), abs=1e-12)


def test_the_default_episode_is_the_documented_gait() -> None:
    assert (EpisodeSpec().k, EpisodeSpec().t) == DOCUMENTED_GAIT == (1.53, 0.07)


def test_the_papers_optimum_walks_but_not_10_steps_on_12_degrees() -> None:
    """[1.53, 0.13] is a 15 cm step at our Z_com (0.80-0.84 m): it walks 10 of 10 on 0 and 6
    degrees, but on 12 degrees it falls before step 10 (docs/simulation.md, "The documented
    good gait")."""
    for slope in (0.0, 6.0):
        assert walk(slope, k=1.53, t=0.13).m == 10
    steep = walk(12.0, k=1.53, t=0.13)
    assert 0 < steep.m < 10
    assert steep.fall is not None, steep.fall


def test_long_fixed_step_on_steep_slope_falls() -> None:
    result = walk(18.0, fixed=0.6)
    assert result.m < 10
    assert result.fall  # the criterion is named
    assert not result.steps[-1].stable
    assert result.steps[-1].failure == result.fall


def test_backward_step_falls() -> None:
    result = walk(12.0, t=-0.3)
    assert result.steps[0].g_m < 0
    assert result.m < 10
    assert result.fall


@pytest.mark.parametrize("slope", [0.0, 6.0, 12.0])
def test_crutch_load_is_plausible(slope: float) -> None:
    result = walk(slope)
    fractions = [st.crutch_load_bw for st in result.steps]
    assert 0.10 <= np.mean(fractions) <= 0.70
    assert result.mean_crutch_load_n == pytest.approx(
        np.mean(fractions) * result.body_mass_kg * 9.81
    )


@pytest.mark.slow
def test_crutch_load_against_slope_disagrees_with_the_paper() -> None:
    """The paper's Table 3 has the crutch load rising with the slope; ours falls, and why.

    With the same fixed 0.10 m step, the mean crutch load goes down from 0 to 12 to 18
    degrees. The mechanism (docs/simulation.md): the crutches carry the statics of the CoM's
    lean ahead of the pivot ankle (the ankle is a pin); the lean at swing start is the same
    within a centimetre on all three slopes, but uphill the tips stand higher, which lengthens
    the moment arm of their push about the ankle, so the same lean needs less push.
    """
    runs = [walk(s, fixed=0.10) for s in (0.0, 12.0, 18.0)]
    assert all(r.m == 10 for r in runs)
    loads = [r.mean_crutch_load_n for r in runs]
    leans = [np.mean([st.lean_m for st in r.steps]) for r in runs]
    assert loads[0] > loads[1] > loads[2]
    assert max(leans) - min(leans) < 0.01, leans


@pytest.mark.parametrize(("mass", "height"), [(55.0, 1.55), (95.0, 1.90)])
def test_other_patients_walk(mass: float, height: float) -> None:
    patient = Patient(mass_kg=mass, height_m=height)
    result = walk(0.0, patient=patient)
    assert result.m == 10, result.fall
    assert result.body_mass_kg == pytest.approx(mass + Exoskeleton().total_kg)


def test_same_inputs_same_metrics_bit_for_bit() -> None:
    spec = EpisodeSpec(k=GOOD_K, t=GOOD_T, slope_deg=6.0, n_steps=3, crutch_jitter_m=0.01, seed=3)
    a, b = run_episode(spec), run_episode(spec)
    assert a.metrics() == b.metrics()
    assert np.array_equal(a.motion.qpos, b.motion.qpos)
    other = run_episode(EpisodeSpec(**{**vars(spec), "seed": 4}))
    assert other.metrics() != a.metrics()  # the seed drives the crutch jitter


def test_recorded_motion_for_playback() -> None:
    result = walk(6.0, 6)
    motion = result.motion
    assert motion.qpos.shape[1] == 17
    rate = (len(motion.t) - 1) / (motion.t[-1] - motion.t[0])
    assert rate >= 30.0
    assert set(np.unique(motion.phase)) == {int(p) for p in Phase}
    assert list(np.unique(motion.step)) == list(range(6))
    assert motion.crutch_force.shape == (len(motion.t), 2)
    assert len(result.swing_paths) == 6


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"slope_deg": 25.0}, "slope_deg"),
        ({"k": float("inf")}, "k"),
        ({"t": float("nan")}, "t"),
        ({"n_steps": 0}, "n_steps"),
        ({"fixed_step_m": float("nan")}, "fixed_step_m"),
        ({"crutch_jitter_m": -1.0}, "crutch_jitter_m"),
    ],
)
def test_bad_spec(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        EpisodeSpec(**kw)


def test_a_step_back_down_the_slope_is_not_stable() -> None:
    result = walk(6.0, n=2, fixed=-0.04)
    assert result.m == 0
    assert result.steps[0].shortfall_m > 0
    assert "behind the stance foot" in result.fall


def test_the_steps_per_metre_inputs_add_up_to_the_episodes() -> None:
    """Each step's crutch impulse, motor work and trunk advance (the per-metre cost's inputs)
    add up to the episode's: nothing is counted twice or lost between steps."""
    r = run_episode(EpisodeSpec(n_steps=3, slope_deg=6.0, record=False))
    assert r.m == 3
    impulse = sum(st.crutch_impulse_n_s for st in r.steps)
    assert impulse == pytest.approx(r.effort.crutch_impulse_n_s, rel=1e-9)
    assert sum(st.positive_work_j for st in r.steps) == pytest.approx(
        r.effort.positive_work_j, rel=1e-9
    )
    assert sum(st.advance_m for st in r.steps) == pytest.approx(r.trunk_advance_m, rel=1e-9)
    assert all(st.positive_work_j > 0 and st.advance_m > 0 for st in r.steps)
    assert r.metrics()["positive_work_bw_per_m"] == pytest.approx(r.positive_work_bw_per_m)
