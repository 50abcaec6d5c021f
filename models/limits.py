"""The product's input limits: what the REST API and the command line accept.

The science modules accept any value that makes sense to compute with; these bounds are what
a clinician or a script may ask of the product, one set for every interface so that the CLI
accepts no value that the API rejects. (The slope, patient and [k, t] limits live with their
science: ``gait.MAX_SLOPE_DEG``, ``patient.MASS_RANGE_KG`` / ``HEIGHT_RANGE_M`` and
``pi2.DEFAULT_KT_LOW`` / ``DEFAULT_KT_HIGH``.)
"""

from __future__ import annotations

MAX_WEIGHT: float = 100.0
"""Largest cost weight w1, w2 or w3 of eq. (7). Only the ratios of the weights matter to PI^2;
the cap keeps every cost finite (weights near 1e308 made them overflow to infinity)."""

MAX_EPISODE_STEPS: int = 12
"""Most steps N of an episode or of a learning job's episodes: an API episode of 12 steps
walks within its 60 s limit."""

MAX_VIEWED_STEPS: int = 20
"""Most steps N of an episode in the live view, and so of a saved profile's gait (which puts
its N on the live view's slider): the page walks its episodes with no time limit, so it may
show more steps than an API episode or a learning job walks (``MAX_EPISODE_STEPS``)."""

MAX_FIXED_STEP_M: float = 0.6
"""Longest fixed step of the baseline gait, m: past any adult's stride on crutches."""

MAX_CRUTCH_JITTER_M: float = 0.05
"""Largest SD of the pilot's crutch placement, m. The gait is tested with 1-5 mm; 5 cm is
already a crutch planted a hand's width off, more would test falls, not the gait."""

MAX_SLOPE_ERROR_DEG: float = 5.0
"""Largest error of a perturbed episode's slope, degrees (``models/perturbation.py``): the
ground's true slope is the planned one give or take this. The issue's certification uses 2;
more than 5 is another slope, not an error in measuring one."""

Z_COM_RANGE_M: tuple[float, float] = (0.3, 1.5)
"""A plausible height (m) of the CoM above the stance ankle, for eq. (1) given by hand: the
HEHA's is 0.80-0.84 m for a 1.75 m patient. A value outside it is most likely Z_com typed in
centimetres (eq. (1)'s own unit) instead of metres."""

ROLLOUTS_RANGE: tuple[int, int] = (2, 10)
"""Rollouts K per PI^2 update: eq. (10) needs two to compare; ten is twice the paper's five."""

MAX_UPDATES: int = 50
"""Most PI^2 updates of a learning job (the paper's budget is 20)."""

MAX_SIGMA: float = 1.0
"""Largest exploration SD of k or of t. t's whole range is 0.9 (``pi2.DEFAULT_KT_LOW`` to
``DEFAULT_KT_HIGH``): a wider noise puts most samples on a limit."""

MAX_LAMBDA: float = 10.0
"""Largest PI^2 temperature lambda of eq. (10) (the default is 0.1; 10 is nearly uniform)."""

MAX_SEED: int = 2**31 - 1
"""Largest random seed: one that fits a 32-bit signed integer, as in most databases and tools."""

MAX_ROBUST_RUNS: int = 16
"""The most perturbed runs that rate one candidate of a learning job: a job of K = 10
rollouts then walks 176 episodes an update."""
ROBUST_RUNS: int = 4
"""A requested job's candidates are each rated by 4 perturbed episodes unless it says
otherwise: issue 24's prototype kept a 0.14 m step walking 17 of 20 at 1 cm of jitter with 4."""
CERTIFY_RUNS: int = 100
"""A requested job's result is certified by 100 perturbed 10-step episodes unless it says
otherwise (issue 24's figure)."""
