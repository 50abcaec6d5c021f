"""Benchmarks: speed figures with a baseline measured in the same run, never timed tests."""

from __future__ import annotations

import time
from collections.abc import Iterator

import mujoco
import numpy as np

from exogait.models.controller import CONTROL_PERIOD_STEPS
from exogait.models.episode import (
    SETTLE_S,
    EpisodeSpec,
    heha_for,
    run_episode,
    standing_pose,
)
from exogait.models.learning import LearnSpec
from exogait.server.runner import EpisodePool, LearningJob


def bench_episode(spec: EpisodeSpec, repeats: int) -> Iterator[str]:
    """Time ``repeats`` episodes, then raw ``mj_step`` replaying their controls open loop.

    The baseline steps the same compiled model through the same sequence of actuator
    commands with no controller, sensing or metrics, so the ratio is the share of the
    episode runner's time that is physics.
    """
    heha = heha_for(spec.patient, float(spec.slope_deg))
    model = heha.model
    run_episode(spec)  # warm up: the model compile and DMP fit are cached
    controls: list[np.ndarray] = []
    wall = 0.0
    sim = 0.0
    for _ in range(repeats):
        controls.clear()
        start = time.perf_counter()
        result = run_episode(spec, on_tick=lambda d: controls.append(d.ctrl.copy()))
        wall += time.perf_counter() - start
        sim += result.sim_time_s
    # The runner also settles the HEHA before its first step: count those physics steps too.
    runner_steps = (sim + repeats * SETTLE_S) / model.opt.timestep
    data = mujoco.MjData(model)
    raw_steps = 0
    start = time.perf_counter()
    for _ in range(repeats):
        standing_pose(heha, data)
        for ctrl in controls:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, nstep=CONTROL_PERIOD_STEPS)
        raw_steps += len(controls) * CONTROL_PERIOD_STEPS
    raw_wall = time.perf_counter() - start
    runner_rate = runner_steps / wall
    raw_rate = raw_steps / raw_wall
    yield f"episodes: {repeats} x {spec.n_steps} steps on {spec.slope_deg:g} deg, m = {result.m}"
    yield f"simulated time per wall time: {sim / wall:.0f}x real time (goal >= 200x)"
    yield f"episode runner: {runner_rate:,.0f} physics steps/s"
    yield f"raw mj_step, same model and controls: {raw_rate:,.0f} steps/s"
    yield f"runner / raw: {runner_rate / raw_rate:.2f} (goal >= 0.5)"
    yield f"(timestep {model.opt.timestep * 1000:g} ms, controller every {CONTROL_PERIOD_STEPS})"


def bench_learn(spec: LearnSpec, workers: int) -> Iterator[str]:
    """Wall time of a whole learning job, and its parallel efficiency.

    The ideal time is the mean one-episode time (measured serially in this run, on the same
    kinds of episodes) x the job's episode count / workers; efficiency = ideal / actual.
    """
    with EpisodePool(workers) as pool:
        pool.warm_up(spec.episode(spec.k0, spec.t0))
        job = LearningJob(spec, pool)
        start = time.perf_counter()
        learner = job.run()
        wall = time.perf_counter() - start
        episodes = sum(1 + len(u.rollouts) for u in learner.history)
        # Serial baseline: re-walk a sample of the job's own episodes in this process.
        sample = [spec.episode(*u.theta) for u in learner.history]
        sample += [spec.episode(r.k, r.t) for u in learner.history[:3] for r in u.rollouts]
        start = time.perf_counter()
        for episode in sample:
            run_episode(episode)
        one = (time.perf_counter() - start) / len(sample)
    ideal = one * episodes / workers
    yield (
        f"job: {len(learner.history) - 1} updates x ({spec.n_rollouts} + 1) episodes of "
        f"{spec.n_steps} steps on {spec.slope_deg:g} deg ({episodes} episodes), "
        f"stopped: {learner.stop_reason}"
    )
    yield f"wall time: {wall:.1f} s on {workers} workers (goal <= 10 s)"
    yield f"one episode, serial: {one * 1000:.0f} ms; ideal {ideal:.1f} s"
    yield f"parallel efficiency: {ideal / wall:.0%} (goal >= 80%)"
