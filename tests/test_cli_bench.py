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
