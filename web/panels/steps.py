"""The episode in words: its summary line (the Playback folder's) and its per-step table."""

from __future__ import annotations

import math

import viser

from exogait.models.episode import EpisodeResult


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def step_table(result: EpisodeResult) -> str:
    """The per-step table (markdown): stable, crutch load, pitch variance, Z_com, g, h."""
    rows = [
        # Lengths in cm with one decimal (1 mm), so that the panel's narrow columns stay apart.
        "| step | swing | stable | load N | %BW | Vp deg² | Z_com cm | g cm | h cm |",
        "|---:|:---:|:---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in result.steps:
        rows.append(
            f"| {s.index + 1} | {s.swing_side} | {'yes' if s.stable else 'no'} "
            f"| {_fmt(s.crutch_load_n)} | {_fmt(100 * s.crutch_load_bw)} "
            f"| {_fmt(s.pitch_variance_deg2, 2)} | {_fmt(100 * s.z_com_m)} "
            f"| {_fmt(100 * s.g_m)} | {_fmt(100 * s.h_m)} |"
        )
    # A clinician reads "BW" as the patient's own weight: 75 kg where the HEHA's is 98 kg.
    total, own = result.body_mass_kg, result.spec.patient.mass_kg
    rows.append(
        f"\n%BW is of patient and exoskeleton together ({total:.0f} kg, the weight legs and "
        f"crutches carry); of the patient's own {own:g} kg it is {total / own:.2f} times as much."
    )
    return "\n".join(rows)


def episode_summary(result: EpisodeResult) -> str:
    """The episode's cost and outcome, and the settings it walked: should a control's last
    change not have reached the server (viser's client drops some), the page says so."""
    spec = result.spec
    walked = f"**{result.m}/{spec.n_steps}** stable steps"
    fall = f" — stopped: {result.fall}" if result.fall else ""
    gait = (
        f"fixed step {spec.fixed_step_m:.2f} m"
        if spec.fixed_step_m is not None
        else f"k {spec.k:.2f}, t {spec.t:.3f} m"
    )
    w = spec.weights
    load = result.mean_crutch_load_n
    mean = (f"mean crutch load {load:.1f} N over the stable steps" if math.isfinite(load)
            else "no stable step to average the crutch load over")  # fmt: skip
    return (
        f"Cost R = **{result.cost:.4f}** ({spec.cost_form}), {walked}, {mean}{fall}. "
        f"Walked: {gait}, {spec.slope_deg:g} deg, weights {w.w1:.2f} / {w.w2:.2f} / {w.w3:.2f}"
    )


class StepTable:
    """The Steps folder's table of the episode shown (empty while the controls describe none)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.table = gui.add_markdown("")

    def show(self, result: EpisodeResult) -> None:
        self.table.content = step_table(result)

    def clear(self) -> None:
        self.table.content = ""
