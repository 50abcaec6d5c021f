"""The size of a reproduction run (``FULL``, ``QUICK``), the experiments' fixed inputs and the
paper's numbers (Huang et al. 2020, Sect. 3.2) that the report sets beside ours."""

from __future__ import annotations

from dataclasses import dataclass

from exogait.models.landscape import K_RANGE, T_RANGE_M, grid_axis

# --- the experiments -------------------------------------------------------------------------

TABLE2_STARTS: tuple[tuple[float, float], ...] = ((2.0, 0.1), (1.74, 0.0), (1.23, -0.2), (1.0, 0.3))
"""The paper's Table 2 initial cases [k, t]."""
LEARN_SLOPE_DEG = 12.0
FIXED_STEPS_M: tuple[float, ...] = (0.10, 0.11, 0.12, 0.13, 0.14, 0.15)
"""Fig. 7's fixed step lengths."""
SLOPES_DEG: tuple[float, ...] = (6.0, 12.0, 18.0)
"""Table 3's slopes."""

# --- the paper's numbers (Sect. 3.2) ---------------------------------------------------------

PAPER_THETA = (1.53, 0.13)
PAPER_STEP_M = 0.147
"""The step of [1.53, 0.13] at Z_com of about 90 cm (README, "Units of Z_com")."""
PAPER_MAX_UPDATES = 20
PAPER_LOAD_START_N = 660.0
PAPER_LOAD_END_N = 360.0
PAPER_FIG7_GAIN_N = 250.0
"""Fig. 7: the learned gait's crutch load is about 250 N below the 0.11 m fixed step's."""
PAPER_TABLE3 = {6.0: (283.4, 10), 12.0: (325.2, 10), 18.0: (408.7, 9)}
"""Table 3: slope -> (average crutch load N, stable steps of 10)."""


@dataclass(frozen=True)
class Settings:
    """The size of a reproduction run."""

    n_updates: int
    learn_steps: int
    compare_steps: int
    grid_k: tuple[float, ...]
    grid_t: tuple[float, ...]
    grid_steps: int = 6


FULL = Settings(
    n_updates=20,
    learn_steps=6,
    compare_steps=10,
    grid_k=grid_axis(K_RANGE, 17),
    grid_t=grid_axis(T_RANGE_M, 25),
)
"""The paper's setting: N = 6 and 20 updates for learning, 10-step comparisons, a 17 x 25
grid (k every 0.1, t every 0.025)."""
QUICK = Settings(
    n_updates=4,
    learn_steps=4,
    compare_steps=6,
    grid_k=grid_axis(K_RANGE, 5),
    grid_t=grid_axis(T_RANGE_M, 5),
)
"""Every table, smaller: 4 updates of 4-step episodes, 6-step comparisons, a 5 x 5 grid."""
