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
    rows.append(f"\n{effort_line(result)}")
    return "\n".join(rows)


def effort_line(result: EpisodeResult) -> str:
    """Speed, the motors' peak torques against the device's limits, the crutches' impulse per
    metre, the arms' peak push and the motors' positive work per metre: what the gait asks of
    the device and of the patient."""
    e, device = result.effort, result.spec.exoskeleton
    return (
        f"Speed {_fmt(result.speed_m_s, 3)} m/s; peak torque hip {e.peak_torque_nm['hip']:.0f} "
        f"of {device.hip_torque_nm:g} N·m, knee {e.peak_torque_nm['knee']:.0f} of "
        f"{device.knee_torque_nm:g} N·m (RMS {e.rms_torque_nm['hip']:.0f} / "
        f"{e.rms_torque_nm['knee']:.0f}); crutch impulse "
        f"{_fmt(result.crutch_impulse_bw_s_per_m, 2)} BW·s per metre; peak arm push "
        f"{result.peak_arm_push_bw:.2f} x the patient's weight; joint work "
        f"{_fmt(result.positive_work_bw_per_m, 3)} per metre and body weight."
    )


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
    w = " / ".join(f"{x:.2f}" for x in (spec.weights.w1, spec.weights.w2, spec.weights.w3,
                                          spec.weights.w4))  # fmt: skip
    load = result.mean_crutch_load_n
    mean = (f"mean crutch load {load:.1f} N over the stable steps" if math.isfinite(load)
            else "no stable step to average the crutch load over")  # fmt: skip
    return (
        f"Cost R = **{result.cost:.4f}** ({spec.cost_form}), {walked}, {mean}{fall}. "
        f"Walked: {gait}, {spec.slope_deg:g} deg, weights {w}"
    )


class StepTable:
    """The Steps folder's table of the episode shown (empty while the controls describe none)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.table = gui.add_markdown("")

    def show(self, result: EpisodeResult) -> None:
        self.table.content = step_table(result)

    def clear(self) -> None:
        self.table.content = ""
