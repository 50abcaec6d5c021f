"""Benchmarks: speed figures with a baseline measured in the same run, never timed tests."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import mujoco
import numpy as np

from exogait.models.controller import CONTROL_PERIOD_STEPS
from exogait.models.episode import (
    SETTLE_S,
    EpisodeResult,
    EpisodeSpec,
    heha_of,
    run_episode,
    standing_pose,
)
from exogait.models.heha import HEHA
from exogait.models.learning import Learner, LearnSpec
from exogait.sessions.runner import EpisodePool, LearningJob


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (for the benches' servers and the tests' servers)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _walk_recording_controls(spec: EpisodeSpec) -> tuple[EpisodeResult, list[np.ndarray]]:
    """Walk ``spec`` and keep the actuator commands of every control tick."""
    controls: list[np.ndarray] = []
    result = run_episode(spec, on_tick=lambda d: controls.append(d.ctrl.copy()))
    return result, controls


def raw_step_rate(heha: HEHA, episodes: list[list[np.ndarray]]) -> float:
    """Raw ``mj_step`` steps/s of ``heha``'s model replaying recorded controls open loop.

    Each episode's commands are replayed from the standing pose with no controller, sensing
    or metrics: what the physics alone costs for the same motion.
    """
    model = heha.model
    data = mujoco.MjData(model)
    steps = 0
    start = time.perf_counter()
    for controls in episodes:
        standing_pose(heha, data)
        for ctrl in controls:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, nstep=CONTROL_PERIOD_STEPS)
        steps += len(controls) * CONTROL_PERIOD_STEPS
    return steps / (time.perf_counter() - start)


def bench_episode(spec: EpisodeSpec, repeats: int) -> Iterator[str]:
    """Time ``repeats`` episodes, then raw ``mj_step`` replaying their controls open loop.

    The baseline steps the same compiled model through the same sequence of actuator
    commands with no controller, sensing or metrics, so the ratio is the share of the
    episode runner's time that is physics, and the raw rate times the timestep is the most
    any runner of this model at this timestep can reach on this machine.
    """
    heha = heha_of(spec)
    model = heha.model
    run_episode(spec)  # warm up: the model compile and DMP fit are cached
    recorded: list[list[np.ndarray]] = []
    wall = 0.0
    sim = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        result, controls = _walk_recording_controls(spec)
        wall += time.perf_counter() - start
        sim += result.sim_time_s
        recorded.append(controls)
    # The runner also settles the HEHA before its first step: simulated time too.
    sim += repeats * SETTLE_S
    runner_steps = sim / model.opt.timestep
    raw_rate = raw_step_rate(heha, recorded)
    runner_rate = runner_steps / wall
    dt = model.opt.timestep
    yield f"episodes: {repeats} x {spec.n_steps} steps on {spec.slope_deg:g} deg, m = {result.m}"
    yield f"simulated time per wall time: {sim / wall:.0f}x real time (goal >= 200x)"
    yield f"episode runner: {runner_rate:,.0f} physics steps/s"
    yield f"raw mj_step, same model and controls: {raw_rate:,.0f} steps/s"
    yield f"runner / raw: {runner_rate / raw_rate:.2f} (goal >= 0.5)"
    yield (
        f"raw mj_step alone: {raw_rate * dt:.0f}x real time, the ceiling of any episode runner "
        f"of this model at this timestep on this machine"
    )
    yield f"(timestep {dt * 1000:g} ms, controller every {CONTROL_PERIOD_STEPS})"


def job_episodes(learner: Learner) -> list[EpisodeSpec]:
    """Every episode a finished job walked, in order: its updates' batches (each candidate's
    perturbed runs) and its certifications."""
    episodes: list[EpisodeSpec] = []
    for u in learner.history:
        thetas = [(e.k, e.t) for e in (u.evaluation, *u.rollouts)]
        episodes += learner.rated_episodes(thetas, u.index)
    for c in learner.certifications:
        episodes += learner.certification_check(learner.history[c["update"]]).specs()
    return episodes


def bench_learn(spec: LearnSpec, workers: int) -> Iterator[str]:
    """Wall time of a whole learning job, and its parallel efficiency.

    The ideal time is the job's own episodes walked again serially in this run, divided by the
    workers; efficiency = ideal / actual.
    """
    with EpisodePool(workers) as pool:
        pool.warm_up(spec.episode(spec.k0, spec.t0))
        job = LearningJob(spec, pool)
        start = time.perf_counter()
        learner = job.run()
        wall = time.perf_counter() - start
        # Serial baseline: re-walk every episode of the job in this process (its perturbed
        # runs and certifications too). A sample is biased either way (measured: the
        # evaluations alone overstate the mean, every fourth batch understates it by 11%:
        # early batches fall sooner than late ones).
        sample = job_episodes(learner)
        episodes = len(sample)
        start = time.perf_counter()
        walked = [_walk_recording_controls(episode) for episode in sample]
        one = (time.perf_counter() - start) / len(sample)
        sim = sum(result.sim_time_s + SETTLE_S for result, _ in walked)
        # Physics alone: the job's simulated seconds at raw mj_step's rate (replaying every
        # episode's controls: the machine's speed drifts within minutes), shared among the
        # workers. A lower bound: it leaves out the controller and the waits at each update.
        heha = heha_of(spec.episode(spec.k0, spec.t0))
        raw_rate = raw_step_rate(heha, [controls for _, controls in walked])
    ideal = one * episodes / workers
    floor = sim / heha.model.opt.timestep / raw_rate / workers
    robust = (
        f" x {spec.robust_runs} perturbed runs, {len(learner.certifications)} certification(s) "
        f"of {spec.certify_runs} runs"
        if spec.robust_runs > 1 or spec.certify_runs
        else ""
    )
    yield (
        f"job: {len(learner.history) - 1} updates x ({spec.n_rollouts} + 1) episodes of "
        f"{spec.n_steps} steps{robust} on {spec.slope_deg:g} deg ({episodes} episodes), "
        f"stopped: {learner.stop_reason}"
    )
    yield f"wall time: {wall:.1f} s on {workers} workers (goal <= 10 s)"
    yield f"one episode, serial: {one * 1000:.0f} ms; ideal {ideal:.1f} s"
    yield f"parallel efficiency: {ideal / wall:.0%} (goal >= 80%)"
    yield (
        f"physics alone: {floor:.1f} s (the job's {sim:,.0f} simulated s at raw mj_step's "
        f"{raw_rate:,.0f} steps/s, on {workers} workers): a lower bound at this machine's speed"
    )


def bench_api(seconds: float = 10.0, clients: int = 4) -> Iterator[str]:
    """Latency of ``GET /api/v1/patients`` while a learning job runs, and episode throughput.

    Starts ``exogait serve`` as its own process on a fresh SQLite database in a temporary
    directory, on a free port of 127.0.0.1, and talks to it over real HTTP.
    """
    import subprocess
    import sys
    import tempfile
    from concurrent.futures import ThreadPoolExecutor
    from pathlib import Path

    import httpx

    from exogait.sessions import open_database
    from exogait.sessions import users as user_store

    exe = str(Path(sys.executable).with_name("exogait"))
    with tempfile.TemporaryDirectory() as tmp:
        db_url = f"sqlite:///{Path(tmp) / 'bench.sqlite3'}"
        db = open_database(db_url)
        _, token = user_store.create_user(db, "bench", "clinician")
        db.close()
        port = free_port()
        proc = subprocess.Popen(
            [exe, "serve", "--port", str(port), "--db", db_url],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        base = f"http://127.0.0.1:{port}"
        headers = {"Authorization": f"Bearer {token}"}
        try:
            for _ in range(300):
                try:
                    httpx.get(f"{base}/health", timeout=1)
                    break
                except httpx.HTTPError:
                    time.sleep(0.1)
            with httpx.Client(base_url=base, headers=headers, timeout=60) as c:
                pid = c.post(
                    "/api/v1/patients", json={"code": "B1", "mass_kg": 75, "height_m": 1.75}
                ).json()["id"]
                c.post(
                    "/api/v1/jobs",
                    json={"patient_id": pid, "k0": 2.0, "t0": 0.1, "n_updates": 50},
                )
                latencies = []
                end = time.perf_counter() + seconds
                while time.perf_counter() < end:
                    start = time.perf_counter()
                    c.get("/api/v1/patients").raise_for_status()
                    latencies.append(time.perf_counter() - start)
                    time.sleep(0.02)
                job_id = c.get("/api/v1/jobs").json()[0]["id"]
                c.post(f"/api/v1/jobs/{job_id}/cancel")

            def episodes(_: int) -> int:
                done = 0
                with httpx.Client(base_url=base, headers=headers, timeout=120) as cl:
                    stop = time.perf_counter() + seconds
                    while time.perf_counter() < stop:
                        cl.post("/api/v1/episodes", json={"n_steps": 6}).raise_for_status()
                        done += 1
                return done

            time.sleep(2)  # let the cancelled job stop
            start = time.perf_counter()
            with ThreadPoolExecutor(clients) as ex:
                total = sum(ex.map(episodes, range(clients)))
            rate = total / (time.perf_counter() - start)
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    lat = np.array(latencies) * 1000
    yield f"GET /api/v1/patients while a learning job runs: {len(lat)} requests"
    yield f"  p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms"
    yield f"POST /api/v1/episodes (6 steps) with {clients} concurrent clients: {rate:.2f} /s"
