"""The learning runs of the study: PI^2 from the four Table 2 starts on 12 degrees and from
case 1's start on Table 3's other slopes, run concurrently on one pool, and their Table 2 and
Fig. 6 rows."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from exogait.models.cost import EQ7_WEIGHTS
from exogait.models.learning import Learner, LearnSpec
from exogait.models.patient import Patient
from exogait.server.reproduce.convergence import updates_to_converge
from exogait.server.reproduce.settings import LEARN_SLOPE_DEG, SLOPES_DEG, TABLE2_STARTS, Settings
from exogait.server.reproduce.tables import fmt, theta_text
from exogait.sessions.runner import EpisodePool, LearningJob, UpdateEvent


@dataclass(frozen=True)
class LearningPlan:
    """Every learning job of the study, by name, and what each table takes from them."""

    specs: dict[str, LearnSpec]
    """Every job: Table 2's cases first, then the slopes that are not one of them."""
    cases: list[str]
    """Table 2's cases, in order (case 1 first)."""
    slopes: dict[float, str]
    """Table 3: slope -> the job that learns on it."""


def learn_spec(
    k0: float, t0: float, slope_deg: float, settings: Settings, patient: Patient
) -> LearnSpec:
    """A learning run of the study's size from [k0, t0] on ``slope_deg``."""
    return LearnSpec(
        k0=k0,
        t0=t0,
        slope_deg=slope_deg,
        n_steps=settings.learn_steps,
        n_updates=settings.n_updates,
        patient=patient,
        # the paper's eq. (7): what its tables and figures rate
        weights=EQ7_WEIGHTS,
        cost_form="normalised",
    )


def plan(settings: Settings, patient: Patient) -> LearningPlan:
    """Table 2's four cases and Table 3's slopes from case 1's start, each spec learned once."""
    specs = {
        f"case {i + 1} [{k0:g}, {t0:g}]": learn_spec(k0, t0, LEARN_SLOPE_DEG, settings, patient)
        for i, (k0, t0) in enumerate(TABLE2_STARTS)
    }
    cases = list(specs)
    k0, t0 = TABLE2_STARTS[0]
    slopes: dict[float, str] = {}
    for slope in SLOPES_DEG:
        spec = learn_spec(k0, t0, slope, settings, patient)
        same = [name for name in cases if specs[name] == spec]
        if same:  # 12 degrees from case 1 is case 1's job: learned once, used twice
            slopes[slope] = same[0]
        else:
            name = f"table 3, {slope:g} deg"
            specs[name] = spec
            slopes[slope] = name
    return LearningPlan(specs, cases, slopes)


def learn_all(
    specs: dict[str, LearnSpec], pool: EpisodePool, say: Callable[[str], None]
) -> dict[str, Learner]:
    """Run the learning jobs concurrently on the one pool (each job's history is a pure
    function of its spec, so running them together changes nothing but the wall time);
    ``say`` gets a line per update of each job."""
    jobs: dict[str, LearningJob] = {}
    for name, spec in specs.items():

        def on_update(event: UpdateEvent, name: str = name) -> None:
            load = fmt(event.crutch_load_n, 0, " N")
            say(
                f"  {name}: update {event.index}/{event.n_updates} "
                f"[k, t] = {theta_text(*event.theta)} cost {event.cost:.4f} "
                f"m {event.m}/{event.n_steps} crutch {load}"
                + (f" ({event.stop_reason})" if event.done else "")
            )

        jobs[name] = LearningJob(spec, pool, on_update=on_update)
    with ThreadPoolExecutor(max_workers=len(jobs)) as threads:
        futures = {name: threads.submit(job.run) for name, job in jobs.items()}
        try:
            return {name: future.result() for name, future in futures.items()}
        except BaseException:
            for job in jobs.values():
                job.cancel()
            raise


def fig6_rows(plan: LearningPlan, learners: dict[str, Learner]) -> list[list[object]]:
    """Fig. 6: every update's evaluation episode of every Table 2 case (``FIG6_COLUMNS``)."""
    rows: list[list[object]] = []
    for i, name in enumerate(plan.cases):
        spec = plan.specs[name]
        for u in learners[name].history:
            ev = u.evaluation
            rows.append(
                [i + 1, spec.k0, spec.t0, u.index, u.theta[0], u.theta[1], ev.cost, ev.m,
                 spec.n_steps, ev.crutch_load_n, ev.pitch_variance_deg2, ev.step_length_m,
                 ev.fall or ""]
            )  # fmt: skip
    return rows


def table2_rows(plan: LearningPlan, learners: dict[str, Learner]) -> list[list[object]]:
    """Table 2: per case, its first evaluation, its learned gait (the job's result) and
    when it converged (``TABLE2_COLUMNS``)."""
    rows: list[list[object]] = []
    for i, name in enumerate(plan.cases):
        learner = learners[name]
        spec = plan.specs[name]
        hist = learner.history
        first, best = hist[0].evaluation, learner.result
        converge = updates_to_converge(
            [u.evaluation.cost for u in hist], [u.evaluation.m for u in hist], spec.n_steps
        )
        rows.append(
            [i + 1, spec.k0, spec.t0, spec.slope_deg, spec.n_steps, spec.n_updates, first.m,
             first.crutch_load_n, best.theta[0], best.theta[1],
             best.evaluation.step_length_m, best.evaluation.m, best.evaluation.cost,
             best.evaluation.crutch_load_n, best.evaluation.pitch_variance_deg2,
             hist[-1].index, converge, learner.stop_reason]
        )  # fmt: skip
    return rows
