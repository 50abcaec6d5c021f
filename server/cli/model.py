"""``exogait model``: a patient's HEHA model as an MJCF file, for MuJoCo's own viewer."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from exogait.models.patient import Patient, Terrain
from exogait.server.cli.common import (
    PatientHeightOption,
    PatientMassOption,
    SlopeOption,
    cannot_write,
    check_output,
    check_slope,
    fail_on,
)
from exogait.server.outputs import replacing


def model(
    xml: Annotated[Path, typer.Option("--xml", help="Where to write the MJCF file.")],
    patient_mass: PatientMassOption = 75.0,
    patient_height: PatientHeightOption = 1.75,
    slope: SlopeOption = 12.0,
) -> None:
    """Write a patient's HEHA model as MJCF, for MuJoCo's own viewer."""
    from exogait.models.heha import to_xml

    try:
        patient = Patient(mass_kg=patient_mass, height_m=patient_height)
        check_slope(slope)
        terrain = Terrain(slope_deg=slope)
    except ValueError as exc:
        fail_on(exc)
    check_output("--xml", xml)
    try:
        with replacing(xml) as f:
            f.write(to_xml(patient, terrain))
    except OSError as exc:
        cannot_write("--xml", xml, exc)
    typer.echo(f"wrote {xml} ({patient_mass:g} kg, {patient_height:g} m, slope {slope:g} deg)")
