"""A patient's body and the terrain: human ranges, exact bounds, and messages that name them."""

import pytest

from exogait.models.gait import check_slope
from exogait.models.patient import Patient, Terrain


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Patient(mass_kg=20), "mass_kg"),
        (lambda: Patient(height_m=2.5), "height_m"),
        (lambda: Patient(mass_kg=float("nan")), "mass_kg"),
        (lambda: Patient(thigh_length_m=0.05), "thigh_length_m"),
        (lambda: Terrain(slope_deg=26), "slope_deg"),
        (lambda: Terrain(slope_deg=-6), "slope_deg"),
        (lambda: Terrain(friction=0.0), "friction"),
    ],
)
def test_bad_patient_or_terrain(make, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_bounds_are_exact_and_messages_do_not_round_a_value_into_range() -> None:
    # 0.35 x 1.4 m is 0.48999999999999994 in floating point; the limit reads 0.49 and is 0.49
    assert Patient(height_m=1.4, thigh_length_m=0.49).thigh_m == 0.49
    with pytest.raises(ValueError, match=r"^slope_deg must be in \[0, 20\], got 20.0000001$"):
        check_slope(20.0000001)
    with pytest.raises(ValueError, match=r"^slope_deg must be in \[-5, 25\], got 25.0000001$"):
        Terrain(slope_deg=25.0000001)
    with pytest.raises(ValueError, match=r"^thigh_length_m must be in \[0.21, 0.49\], got 0.4901$"):
        Patient(height_m=1.4, thigh_length_m=0.4901)


def test_a_terrain_may_be_a_little_downhill_or_past_the_planned_slopes() -> None:
    """A perturbed episode walks the planned slope plus its error (``models/perturbation.py``):
    0-20 degrees planned, the ground up to 5 degrees off either end."""
    assert Terrain(slope_deg=-5.0).slope_deg == -5.0 and Terrain(slope_deg=25.0).slope_deg == 25.0
    with pytest.raises(ValueError, match=r"^slope_deg must be in \[0, 20\], got -1$"):
        check_slope(-1.0)
