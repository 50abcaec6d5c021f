"""The study's experiments (``exogait.server.reproduce.experiments``) over a ``walk`` that
walks no episode: which episodes each asks for, in one batch, and how a result becomes a row."""

from types import SimpleNamespace

from exogait.models.patient import Patient
from exogait.server import reproduce as rp
from exogait.server.reproduce import experiments

PATIENT = Patient()


class FakeWalk:
    """Answers every spec with made-up metrics drawn from the spec, and keeps each batch."""

    def __init__(self) -> None:
        self.batches: list[list] = []

    def __call__(self, specs: list) -> list:
        self.batches.append(list(specs))
        return [self.result(spec) for spec in specs]

    @staticmethod
    def result(spec) -> SimpleNamespace:
        falls = spec.fixed_step_m == 0.15  # one episode with no stable step: NaN means
        steps = [SimpleNamespace(g_m=0.1 + spec.t, z_com_m=0.9)] * (0 if falls else 2)
        return SimpleNamespace(
            m=0 if falls else spec.n_steps,
            cost=spec.k + spec.t,
            mean_crutch_load_n=float("nan") if falls else 300.0 + spec.slope_deg,
            mean_pitch_variance_deg2=float("nan") if falls else 1.5,
            steps=steps,
            fall="tipped" if falls else None,
        )


def test_fig7_walks_learned_fixed_and_the_papers_gait_in_one_batch() -> None:
    walk = FakeWalk()
    rows = experiments.fig7_rows(walk, PATIENT, 6, (1.2, 0.05))
    assert len(walk.batches) == 1
    assert all(len(r) == len(rp.FIG7_COLUMNS) for r in rows)
    assert [r[0] for r in rows] == [
        "learned (case 1)",
        *[f"fixed {g:.2f} m" for g in rp.FIXED_STEPS_M],
        "paper's [1.53, 0.13]",
    ]
    assert [r[1] for r in rows] == ["learned"] + ["fixed"] * len(rp.FIXED_STEPS_M) + ["paper theta"]
    assert rows[0][2:5] == [1.2, 0.05, None]
    assert rows[1][2:5] == [None, None, 0.10]  # a fixed step has no [k, t]
    assert rows[-1][2:4] == list(rp.PAPER_THETA)
    assert all(spec.slope_deg == 12.0 and not spec.record for spec in walk.batches[0])
    fell = rows[rp.FIXED_STEPS_M.index(0.15) + 1]
    assert fell[7:11] == [0, None, None, None]  # no stable step: empty cells, not NaN
    assert fell[12] == "tipped" and rows[0][12] == ""


def test_table3_pairs_each_slopes_learned_gait_with_the_papers() -> None:
    walk = FakeWalk()
    learners = {
        slope: SimpleNamespace(
            spec=SimpleNamespace(k0=2.0, t0=0.1, n_steps=4),
            history=[SimpleNamespace(index=i) for i in range(3)],
            stop_reason="converged",
            result=SimpleNamespace(theta=(1.0 + slope / 100, 0.02)),
        )
        for slope in rp.SLOPES_DEG
    }
    rows = experiments.table3_rows(walk, PATIENT, 6, learners)
    (batch,) = walk.batches
    assert [(s.slope_deg, s.k) for s in batch] == [
        pair for slope in rp.SLOPES_DEG for pair in ((slope, 1.0 + slope / 100), (slope, 1.53))
    ]
    assert [r[0] for r in rows] == list(rp.SLOPES_DEG)
    assert all(len(r) == len(rp.TABLE3_COLUMNS) for r in rows)
    assert rows[0][1:8] == [2.0, 0.1, 4, 2, "converged", 1.06, 0.02]
    assert rows[0][-2:] == [6, 306.0]  # the paper's gait on the same slope


def test_landscape_walks_the_grid_t_outer_k_inner() -> None:
    walk = FakeWalk()
    settings = rp.Settings(1, 1, 1, grid_k=(1.0, 2.0), grid_t=(0.0, 0.1, 0.2), grid_steps=3)
    rows = experiments.landscape_rows(walk, PATIENT, settings)
    assert [(r[0], r[1]) for r in rows] == [(k, t) for t in (0.0, 0.1, 0.2) for k in (1.0, 2.0)]
    assert all(len(r) == len(rp.LANDSCAPE_COLUMNS) for r in rows)
    assert all(s.n_steps == 3 and s.slope_deg == rp.LEARN_SLOPE_DEG for s in walk.batches[0])
    assert rows[0][2:] == [3, 3, 1.0, 312.0, 1.5, 0.1, 0.9, ""]
