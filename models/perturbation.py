"""What a gait meets off the simulator's ideal: the perturbed episodes of a certification.

A gait rated by one noise-free episode can sit at the edge of a fall (docs/learning.md). A
``Perturbation`` says how far the world an episode walks may differ from the one planned for,
in the four ways of issue 24 (defaults are its figures):

- **crutch placement**: the pilot plants each crutch tip off by a normal error of SD
  ``crutch_sd_m`` (``EpisodeSpec.crutch_jitter_m``, drawn by the controller seeded with the
  episode's seed);
- **slope**: the ground's true slope is the planned one plus a uniform error in
  [-``slope_error_deg``, +``slope_error_deg``]. The gait still plans with the planned slope
  (eq. (2): h = g tan(theta)); the MuJoCo terrain is built with the true one, and the pilot
  plants the crutch tips on the ground as it is. A flat plan may so be walked a little
  downhill: the terrain takes slopes down to -``limits.MAX_SLOPE_ERROR_DEG``
  (``patient.TERRAIN_SLOPE_RANGE_DEG``), never clamped to the planned range, which would
  make every error of a flat plan uphill;
- **friction**: the ground's friction coefficient uniform in ``friction_range``;
- **patient mass**: the body walked weighs the patient's mass times a uniform factor in
  [1 - ``mass_error``, 1 + ``mass_error``] (Winter's segment fractions of it, so every
  segment, and the arms' push, which is a fraction of body weight, scale with it).

``perturbed`` draws one episode for a seed, the same bit for bit for the same seed. The three
uniform draws are made whatever the sizes, in a fixed order, so one seed gives the same
relative errors under another perturbation (common random numbers).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from exogait.models.checks import in_range, integer_at_least, non_negative, shown
from exogait.models.limits import MAX_CRUTCH_JITTER_M, MAX_SEED, MAX_SLOPE_ERROR_DEG
from exogait.models.patient import FRICTION_RANGE, MASS_RANGE_KG

if TYPE_CHECKING:  # MuJoCo loads with the episodes walked, not with the CLI's help
    from exogait.models.episode import EpisodeSpec

MAX_MASS_ERROR = 0.5
"""The mass error must be below this fraction: at 0.5 a patient could weigh half or 1.5 times
what was measured, another patient rather than an error of the scales."""

DEFAULT_FRICTION_RANGE = (0.7, 0.9)
"""Issue 24's friction: dry to damp pavement or a ramp's rubber mat, for rubber crutch tips
and soles (the model's own 0.9 is the top of it)."""

TERRAIN_STREAM = 1
"""The draws of the terrain and the mass come from ``default_rng([seed, TERRAIN_STREAM])``:
the controller draws the crutch jitter from ``default_rng(seed)`` (``run_episode``), and the
same stream would tie the slope error to the first crutch placement's."""


@dataclass(frozen=True)
class Perturbation:
    """How far a perturbed episode's world may be from the planned one (module docstring).

    ``crutch_sd_m``: SD of the crutch placement, m. ``slope_error_deg``: the largest slope
    error, degrees. ``friction_range``: (lowest, highest) friction coefficient, or None to keep
    the planned episode's. ``mass_error``: the largest relative error of the patient's mass.
    """

    crutch_sd_m: float = 0.01
    slope_error_deg: float = 2.0
    friction_range: tuple[float, float] | None = DEFAULT_FRICTION_RANGE
    mass_error: float = 0.10

    def __post_init__(self) -> None:
        non_negative("crutch_sd_m", self.crutch_sd_m)
        in_range("crutch_sd_m", self.crutch_sd_m, 0.0, MAX_CRUTCH_JITTER_M)
        non_negative("slope_error_deg", self.slope_error_deg)
        in_range("slope_error_deg", self.slope_error_deg, 0.0, MAX_SLOPE_ERROR_DEG)
        if self.friction_range is not None:
            pair = tuple(self.friction_range)
            if len(pair) != 2:
                raise ValueError(f"friction_range must be (lowest, highest), got {pair!r}")
            low, high = (in_range("friction_range", f, *FRICTION_RANGE) for f in pair)
            if low > high:
                raise ValueError(
                    f"friction_range must run from the lowest to the highest, got "
                    f"{shown(low)} > {shown(high)}"
                )
            object.__setattr__(self, "friction_range", (low, high))
        error = non_negative("mass_error", self.mass_error)
        if error >= MAX_MASS_ERROR:
            raise ValueError(f"mass_error must be in [0, {MAX_MASS_ERROR}), got {shown(error)}")

    @classmethod
    def crutch_only(cls, crutch_sd_m: float) -> Perturbation:
        """Only the crutch placement perturbed: the planned slope, friction and mass."""
        return cls(crutch_sd_m=crutch_sd_m, slope_error_deg=0.0, friction_range=None,
                   mass_error=0.0)  # fmt: skip

    @property
    def perturbs_nothing(self) -> bool:
        """Every perturbed episode would be the planned one."""
        friction_fixed = (
            self.friction_range is None or self.friction_range[0] == self.friction_range[1]
        )
        return (
            self.crutch_sd_m == 0.0
            and self.slope_error_deg == 0.0
            and friction_fixed
            and self.mass_error == 0.0
        )

    def check_base(self, base: EpisodeSpec) -> None:
        """Raise ``ValueError`` (naming ``mass_error``) if some draw could not be walked: a
        mass error that takes the patient out of the human range ``MASS_RANGE_KG``. (Any slope
        error the perturbation allows fits the terrain's range around any planned slope.)"""
        mass = base.patient.mass_kg
        low, high = mass * (1.0 - self.mass_error), mass * (1.0 + self.mass_error)
        if low < MASS_RANGE_KG[0] or high > MASS_RANGE_KG[1]:
            raise ValueError(
                f"mass_error must keep the patient's {shown(mass)} kg within "
                f"[{shown(MASS_RANGE_KG[0])}, {shown(MASS_RANGE_KG[1])}] kg: "
                f"{shown(self.mass_error)} gives {low:.1f}-{high:.1f} kg"
            )

    def describe(self) -> str:
        """What is perturbed, in words: "crutch jitter 0.01 m SD, slope error +-2 deg, ..."."""
        parts = []
        if self.crutch_sd_m:
            parts.append(f"crutch jitter {self.crutch_sd_m:g} m SD")
        if self.slope_error_deg:
            parts.append(f"slope error +-{self.slope_error_deg:g} deg")
        if self.friction_range is not None:
            low, high = self.friction_range
            parts.append(f"friction {low:g}" if low == high else f"friction {low:g}-{high:g}")
        if self.mass_error:
            parts.append(f"mass +-{100 * self.mass_error:g} %")
        return ", ".join(parts) or "nothing perturbed"

    def as_dict(self) -> dict[str, float | list[float] | None]:
        """The perturbation as JSON fields (``friction_range`` a list of two, or null)."""
        return {
            "crutch_sd_m": self.crutch_sd_m,
            "slope_error_deg": self.slope_error_deg,
            "friction_range": None if self.friction_range is None else list(self.friction_range),
            "mass_error": self.mass_error,
        }


def perturbed(base: EpisodeSpec, perturbation: Perturbation, seed: int) -> EpisodeSpec:
    """The episode ``base`` walked in a world drawn for ``seed`` (0 to ``MAX_SEED``), with
    no motion recorded: the same seed gives the same spec bit for bit.

    ``base`` is the planned episode: its slope error, friction, crutch jitter and seed are
    replaced by the drawn ones (its friction kept if ``friction_range`` is None), its
    patient's mass scaled. ``ValueError`` if a draw could not be walked (``check_base``).
    """
    integer_at_least("seed", seed, 0)
    if seed > MAX_SEED:
        raise ValueError(f"seed must be at most {MAX_SEED}, got {seed}")
    perturbation.check_base(base)
    u_slope, u_friction, u_mass = np.random.default_rng([seed, TERRAIN_STREAM]).random(3)
    friction = base.friction
    if perturbation.friction_range is not None:
        low, high = perturbation.friction_range
        friction = low + (high - low) * float(u_friction)
    # 2u - 1 is uniform in [-1, 1); the error is 0.0, never -0.0, when its size is 0.
    slope_error = perturbation.slope_error_deg * (2.0 * float(u_slope) - 1.0) + 0.0
    mass = base.patient.mass_kg * (1.0 + perturbation.mass_error * (2.0 * float(u_mass) - 1.0))
    return dataclasses.replace(
        base,
        patient=dataclasses.replace(base.patient, mass_kg=mass),
        slope_error_deg=slope_error,
        friction=friction,
        crutch_jitter_m=perturbation.crutch_sd_m,
        seed=seed,
        record=False,
    )
