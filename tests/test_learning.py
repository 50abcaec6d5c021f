"""Learning jobs: PI^2 over real episodes, parallel rollouts, cancel and resume."""

import json
import threading
from functools import cache

import pytest

from exogait.models.learning import (
    EpisodeSummary,
    Learner,
    LearnSpec,
    UpdateRecord,
    run_seeds,
)
from exogait.models.patient import Exoskeleton, Patient
from exogait.models.perturbation import Perturbation
from exogait.sessions.runner import Cancelled, EpisodePool, LearningJob, UpdateEvent

# A small job: short episodes, few rollouts and updates, on a gentle slope.
SMALL = LearnSpec(k0=2.0, t0=0.1, slope_deg=6.0, n_steps=2, n_rollouts=3, n_updates=3, seed=5)
PAPER_STARTS = [(2.0, 0.1), (1.74, 0.0), (1.23, -0.2), (1.0, 0.3)]


@pytest.fixture(scope="module")
def pool():
    with EpisodePool(2) as p:
        yield p


def history(learner: Learner) -> list[dict]:
    return [u.to_dict() for u in learner.history]


@cache
def small_uninterrupted() -> tuple[dict, ...]:
    return tuple(history(LearningJob(SMALL, EpisodePool(1)).run()))


@pytest.mark.slow
def test_worker_count_does_not_change_the_history(pool: EpisodePool) -> None:
    two = history(LearningJob(SMALL, pool).run())
    assert two == list(small_uninterrupted())
    assert len(two) == SMALL.n_updates + 1  # every update, plus the final evaluation


def test_events_per_update(pool: EpisodePool) -> None:
    events: list[UpdateEvent] = []
    learner = LearningJob(SMALL, pool, on_update=events.append).run()
    assert [e.index for e in events] == list(range(len(learner.history)))
    assert events[-1].done and not any(e.done for e in events[:-1])
    assert events[-1].stop_reason in {"converged", "update limit"}
    assert all(e.elapsed_s > 0 for e in events)
    assert all(e.eta_s is not None and e.eta_s >= 0 for e in events[:-1])
    json.dumps([e.to_dict() for e in events])


@pytest.mark.slow
def test_cancel_within_one_update_then_resume_matches_uninterrupted(pool: EpisodePool) -> None:
    checkpoints: list[dict] = []
    job = LearningJob(SMALL, pool, on_checkpoint=checkpoints.append)
    seen = threading.Event()

    def on_update(event: UpdateEvent) -> None:
        if event.index == 0:
            job.cancel()
            seen.set()

    job.subscribe(on_update)
    with pytest.raises(Cancelled):
        job.run()
    assert seen.is_set()
    # cancelled right after update 0: no further update ran
    assert len(job.learner.history) == 1 and len(checkpoints) == 1
    state = json.loads(json.dumps(checkpoints[-1]))  # survives storage as JSON
    resumed = LearningJob(SMALL, pool, checkpoint=state).run()
    assert history(resumed) == list(small_uninterrupted())


def test_checkpoint_from_another_spec_is_refused(pool: EpisodePool) -> None:
    learner = Learner(SMALL)
    other = LearnSpec(k0=1.9, t0=0.1, slope_deg=6.0, n_steps=2, n_rollouts=3, n_updates=3)
    with pytest.raises(ValueError, match="different learning spec"):
        LearningJob(other, pool, checkpoint=learner.state_dict())


def test_update_record_round_trip() -> None:
    record = LearningJob(SMALL, EpisodePool(1)).run().history[0]
    assert UpdateRecord.from_dict(json.loads(json.dumps(record.to_dict()))) == record
    assert LearnSpec.from_dict(json.loads(json.dumps(SMALL.to_dict()))) == SMALL


def test_a_job_walks_its_device_and_keeps_it() -> None:
    """The device's torque limits are part of the job: every episode walks them, and a stored
    spec gives them back (one stored before them walks the default device)."""
    device = Exoskeleton(hip_torque_nm=110.0, knee_torque_nm=90.0)
    spec = LearnSpec(k0=2.0, t0=0.1, n_steps=2, exoskeleton=device)
    assert spec.episode(2.0, 0.1).exoskeleton == device
    assert LearnSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    older = {key: v for key, v in spec.to_dict().items() if key != "exoskeleton"}
    assert LearnSpec.from_dict(older).exoskeleton == Exoskeleton()


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"n_rollouts": 1}, "n_rollouts"),
        ({"lam": 0.0}, "lam"),
        ({"lam": -1.0}, "lam"),
        ({"sigma": (-0.1, 0.1)}, "sigma"),
        ({"n_updates": 0}, "n_updates"),
        ({"k0": 5.0}, "k0"),
        ({"t0": -0.9}, "t0"),
        ({"t0": float("nan")}, "t0"),
        ({"slope_deg": 30.0}, "slope_deg"),
        ({"n_steps": 0}, "n_steps"),
        ({"robust_runs": 0}, "robust_runs"),
        ({"robust_runs": 17}, "robust_runs"),
        ({"risk": "cvar"}, "risk cvar needs robust_runs of 2 or more"),
        ({"robust_runs": 2, "risk": "worst"}, "risk must be one of mean, cvar"),
        ({"certify_runs": -1}, "certify_runs"),
        ({"certify_runs": 101}, "certify_runs"),
        ({"certify_runs": 5, "certify_pass": 0.0}, "certify_pass must be above 0"),
        ({"certify_pass": 1.5}, "certify_pass"),
        ({"certify_candidates": 0}, "certify_candidates"),
        ({"robust_runs": 2, "perturbation": Perturbation(0.0, 0.0, None, 0.0)}, "perturbs nothing"),
        (
            {
                "robust_runs": 2,
                "patient": Patient(140.0, 1.8),
                "perturbation": Perturbation(mass_error=0.2),
            },
            "mass_error",
        ),  # fmt: skip
    ],
)
def test_bad_spec(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        LearnSpec(**kw)


def test_bad_worker_count() -> None:
    with pytest.raises(ValueError, match="workers"):
        EpisodePool(0)


def test_result_is_the_best_evaluated_update_not_the_last() -> None:
    def record(index: int, cost: float, m: int) -> UpdateRecord:
        ev = EpisodeSummary(1.0 + index, 0.05, cost, m, None, None, 0.05, None, ())
        return UpdateRecord(index, (1.0 + index, 0.05), ev, (), None, (0.1, 0.1))

    learner = Learner(SMALL)
    with pytest.raises(RuntimeError, match="no update"):
        _ = learner.result
    # A gait that walks, a cheaper one, an equally cheap later one, and a last one that falls.
    learner.history = [record(0, 0.07, 2), record(1, 0.065, 2), record(2, 0.065, 2),
                       record(3, 3.06, 1)]  # fmt: skip
    assert learner.result.index == 1
    assert learner.result.theta == (2.0, 0.05)


@pytest.fixture(scope="module")
def paper_runs(pool: EpisodePool) -> dict[tuple[float, float], Learner]:
    """The paper's Table 2 setting: 12 deg, N = 6, K = 5, up to 20 updates, from each start."""
    return {s: LearningJob(LearnSpec(k0=s[0], t0=s[1]), pool).run() for s in PAPER_STARTS}


LEARNING_STARTS = PAPER_STARTS[:3]
"""The starts from which seed 0 learns a gait that walks all 6 steps. From [1, 0.3], a 31 cm
step, every gait PI^2 tries in 20 updates falls in the first step (docs/learning.md)."""


@pytest.mark.slow
def test_every_paper_start_learns_a_stable_gait(paper_runs) -> None:
    best = min(
        u.evaluation.cost
        for learner in paper_runs.values()
        for u in learner.history
        if u.evaluation.m == 6
    )
    for start, learner in paper_runs.items():
        assert len(learner.history) <= 21
        final = learner.result.evaluation
        if start not in LEARNING_STARTS:
            assert final.m == 0, (start, final.m)  # as documented: if it learns now, say so
            continue
        assert final.m == 6, start
        assert final.cost <= 1.05 * best, (start, final.cost, best)


@pytest.mark.slow
def test_learned_step_lengths_agree_and_are_useful(paper_runs) -> None:
    """The cost per metre walked lengthens the step to about 0.15 m (eq. (7) shortened it)."""
    lengths = [paper_runs[s].result.evaluation.step_length_m for s in LEARNING_STARTS]
    assert max(lengths) - min(lengths) <= 0.02, lengths
    assert min(lengths) >= 0.12, lengths


@pytest.mark.slow
def test_the_walking_start_learns_a_longer_cheaper_step(paper_runs) -> None:
    """[2, 0.1] and [1.74, 0] walk all 6 steps at the start; [1.23, -0.2] (a backward step)
    and [1, 0.3] (a 31 cm step) fall in the first. From [2, 0.1] the learned gait walks a
    longer step for a lower cost per metre."""
    first = paper_runs[(2.0, 0.1)].history[0].evaluation
    assert first.m == 6 and paper_runs[(1.74, 0.0)].history[0].evaluation.m == 6
    learned = paper_runs[(2.0, 0.1)].result.evaluation
    assert learned.step_length_m > first.step_length_m and learned.cost < first.cost
    for start in PAPER_STARTS[2:]:
        assert paper_runs[start].history[0].evaluation.m == 0


@pytest.mark.slow
@pytest.mark.parametrize(("start", "seed"), [((1.23, -0.2), 1), ((1.0, 0.3), 6)])
def test_falling_starts_learn_to_walk_with_other_seeds(
    pool: EpisodePool, start: tuple[float, float], seed: int
) -> None:
    """From [1.23, -0.2] every nearby gait steps backwards and falls in step 0; with eq. (12)
    as printed, seeds 1 and 2 never found a stable step in 20 updates (README); leaving out
    the steps that carry no information (``pi2.informative_steps``), seed 1 must (seed 2 does
    not since the straight-stance gait: docs/learning.md). From [1, 0.3]
    seed 6 (a held-out seed) was trapped in a dip of the fall cost while its exploration
    decayed; exploration now narrows only once a gait of the batch completes a step."""
    learner = Learner(LearnSpec(k0=start[0], t0=start[1], seed=seed))
    while not learner.done:
        record = learner.tell(pool.walk(learner.next_batch()))
        if record.evaluation.m == 6:
            break
    assert record.evaluation.m == 6, (seed, record.theta, record.evaluation.fall)


def test_pool_recovers_after_a_worker_dies() -> None:
    import os
    import signal
    from concurrent.futures.process import BrokenProcessPool

    spec = SMALL.episode(2.0, 0.1)
    with EpisodePool(2) as pool:
        pool.warm_up(spec)
        for pid in list(pool._executor._processes):  # a worker killed from outside
            os.kill(pid, signal.SIGKILL)
        with pytest.raises(BrokenProcessPool):
            pool.walk([spec, spec])
        assert [r.m for r in pool.walk([spec, spec])] == [2, 2]


# A small robust job: each candidate rated by 2 perturbed runs, its result certified by 4.
ROBUST = LearnSpec(k0=2.0, t0=0.1, slope_deg=6.0, n_steps=2, n_rollouts=2, n_updates=2, seed=3,
                   robust_runs=2, certify_runs=4, certify_candidates=2)  # fmt: skip


def test_robust_candidates_of_an_update_walk_the_same_worlds() -> None:
    """Common random numbers: every candidate of an update meets the same M worlds, each
    update new ones, and one run per candidate is the paper's noise-free episode."""
    learner = Learner(ROBUST)
    batch = learner.next_batch()
    assert len(batch) == (1 + ROBUST.n_rollouts) * ROBUST.robust_runs
    worlds = [(s.seed, s.slope_error_deg, s.friction, s.patient.mass_kg) for s in batch]
    assert worlds[0:2] == worlds[2:4] == worlds[4:6] and worlds[0] != worlds[1]
    assert [s.seed for s in batch[:2]] == run_seeds(ROBUST.seed, 0, 2)
    assert run_seeds(ROBUST.seed, 1, 2) != run_seeds(ROBUST.seed, 0, 2)
    assert len({(s.k, s.t) for s in batch}) == 3
    plain = Learner(SMALL).next_batch()
    assert all(s.slope_error_deg == 0.0 and s.crutch_jitter_m == 0.0 for s in plain)


def test_a_robust_job_certifies_its_result_and_resumes_exactly(pool: EpisodePool) -> None:
    checkpoints: list[dict] = []
    learner = LearningJob(ROBUST, pool, on_checkpoint=checkpoints.append).run()
    assert learner.done and learner.stop_reason is not None
    assert all(u.evaluation.runs == 2 for u in learner.history)
    certs = learner.certifications
    assert 1 <= len(certs) <= ROBUST.certify_candidates
    assert all(c["runs"] == 4 and c["n_steps"] == 10 for c in certs)
    assert [c["passed"] for c in certs] == [c["walked"] >= 0.95 * 4 for c in certs]
    # the result is the first candidate that passed, else the cheapest evaluated update
    passed = [c for c in certs if c["passed"]]
    if passed:
        assert learner.result.index == passed[0]["update"]
        assert learner.result_certification == passed[0]
    else:
        assert learner.result == min(learner.history, key=lambda u: u.evaluation.cost)
    # the certification is the one `exogait certify` walks for the same gait: seeds 0-3
    check = learner.certification_check(learner.history[certs[0]["update"]])
    assert list(check.seeds) == [0, 1, 2, 3]
    walked = sum(r.m == 10 for r in pool.walk(check.specs()))
    assert walked == certs[0]["walked"]
    # a checkpoint taken after the learning, before its certification, resumes to the same end
    before = next(c for c in checkpoints if c["stop_reason"] and not c["certifications"])
    resumed = LearningJob(ROBUST, pool, checkpoint=before).run()
    assert resumed.certifications == certs
    assert [u.to_dict() for u in resumed.history] == [u.to_dict() for u in learner.history]
    assert LearnSpec.from_dict(json.loads(json.dumps(ROBUST.to_dict()))) == ROBUST
