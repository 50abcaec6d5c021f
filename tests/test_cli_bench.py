"""``exogait bench``: the speed benchmarks' commands (their figures: test_web_bench.py)."""

from __future__ import annotations

import re

from test_cli import exogait


def test_bench_episode_prints_its_figures_and_the_physics_ceiling() -> None:
    out = exogait("bench", "episode", "--steps", "1", "--repeats", "1")
    assert out.exit_code == 0, out.stderr
    ratio = re.search(r"runner / raw: ([0-9.]+)", out.stdout)
    ceiling = re.search(r"raw mj_step alone: ([0-9]+)x real time", out.stdout)
    assert ratio and ceiling, out.stdout
    assert float(ratio.group(1)) > 0 and int(ceiling.group(1)) > 0


def test_bench_learn_counts_every_episode_a_robust_job_walked() -> None:
    """The benchmark of a learning job (here a tiny robust one, straight from the science so
    that the test takes seconds): its episodes count every perturbed run and certification,
    and it prints the physics floor it is measured against."""
    from exogait.models.learning import LearnSpec
    from exogait.server.bench.learning import bench_learn

    spec = LearnSpec(k0=2.0, t0=0.1, slope_deg=6.0, n_steps=1, n_rollouts=2, n_updates=1,
                     robust_runs=2, certify_runs=2)  # fmt: skip
    lines = list(bench_learn(spec, 1))
    # 2 updates' batches of (2 + 1) and 1 candidates x 2 runs, then 2 certification runs
    # per candidate certified (at least one)
    episodes = int(re.search(r"\((\d+) episodes\)", lines[0]).group(1))
    assert episodes in (8 + 2, 8 + 4), lines[0]
    assert "x 2 perturbed runs" in lines[0] and "physics alone" in lines[-1], lines
