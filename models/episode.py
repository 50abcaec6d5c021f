"""One episode: the HEHA walks N steps up the slope; per-step metrics, falls, the cost of eq. (7).

``run_episode`` walks an ``EpisodeSpec`` by physics: the HEHA stands on the slope, settles,
then the gait controller takes the steps while every control tick is checked for a fall and
measured. What ends an episode (falls, and steps that are not stable) is ``falls.py``; what
it produced (per-step metrics, the motion, the cost) is ``episode_result.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import mujoco
import numpy as np

from exogait.models.checks import finite, in_range, integer_at_least, non_negative
from exogait.models.controller import CONTROL_PERIOD_STEPS, SWING_S, GaitController, Phase, StepPlan
from exogait.models.cost import (
    DEFAULT_COST_FORM,
    CostForm,
    CostWeights,
    StepCostInput,
    stable_steps,
    step_costs,
)
from exogait.models.cost import GRAVITY_M_S2 as GRAVITY
from exogait.models.effort import EffortMeter
from exogait.models.episode_result import EpisodeResult, Motion, StepMetrics
from exogait.models.falls import (
    MID_SWING,
    GroundContacts,
    fall_criterion,
    landing_shortfall,
    step_failure,
)
from exogait.models.gait import (
    DOCUMENTED_GAIT,
    SwingGoal,
    check_slope,
    fixed_step_goal,
    swing_goal,
)
from exogait.models.heha import HEHA, build
from exogait.models.heha_geometry import SIDES
from exogait.models.ik import crutch_ik, leg_ik
from exogait.models.limits import MAX_SLOPE_ERROR_DEG
from exogait.models.patient import FRICTION_RANGE, Exoskeleton, Patient, Terrain
from exogait.models.pelvis_plan import STANCE_REACH
from exogait.models.sensing import read_sensors

SETTLE_S = 0.6
RECORD_EVERY_TICKS = 2
"""Record the motion every 2 control ticks (50 Hz) unless a spec asks otherwise."""


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that defines an episode; the same spec gives the same result bit for bit."""

    k: float = DOCUMENTED_GAIT[0]
    t: float = DOCUMENTED_GAIT[1]
    slope_deg: float = 12.0
    n_steps: int = 6
    fixed_step_m: float | None = None
    patient: Patient = field(default_factory=Patient)
    exoskeleton: Exoskeleton = field(default_factory=Exoskeleton)
    """The device: its masses and the hip and knee motors' torque limits."""
    weights: CostWeights = field(default_factory=CostWeights)
    """The cost's weights; an eq. (7) form needs w4 = 0 (``cost.EQ7_WEIGHTS``)."""
    cost_form: CostForm = DEFAULT_COST_FORM
    seed: int = 0
    crutch_jitter_m: float = 0.0
    slope_error_deg: float = 0.0
    """The ground's true slope less the planned ``slope_deg``, degrees: eq. (2) plans the
    steps for ``slope_deg``, the physics walks ``terrain`` (a perturbed episode's,
    ``models/perturbation.py``)."""
    friction: float = Terrain().friction
    """The ground's friction coefficient (and the feet's and crutch tips')."""
    record: bool = True
    record_every_ticks: int = RECORD_EVERY_TICKS

    def __post_init__(self) -> None:
        finite("k", self.k)
        finite("t", self.t)
        check_slope(self.slope_deg)
        in_range("slope_error_deg", self.slope_error_deg, -MAX_SLOPE_ERROR_DEG, MAX_SLOPE_ERROR_DEG)
        in_range("friction", self.friction, *FRICTION_RANGE)
        integer_at_least("n_steps", self.n_steps, 1)
        if self.fixed_step_m is not None:
            finite("fixed_step_m", self.fixed_step_m)
        integer_at_least("seed", self.seed, 0)
        non_negative("crutch_jitter_m", self.crutch_jitter_m)
        integer_at_least("record_every_ticks", self.record_every_ticks, 1)
        self.weights.check_form(self.cost_form)

    @property
    def terrain(self) -> Terrain:
        """The ground the episode walks: the planned slope plus its error, and its friction."""
        return Terrain(self.slope_deg + self.slope_error_deg, self.friction)


@lru_cache(maxsize=16)
def heha_for(
    patient: Patient,
    slope_deg: float,
    exoskeleton: Exoskeleton | None = None,
    friction: float = Terrain().friction,
) -> HEHA:
    """The compiled model of a patient in a device on a slope (the default device if None);
    cached, models are never modified."""
    return build(patient, Terrain(slope_deg, friction), exoskeleton)


def heha_of(spec: EpisodeSpec) -> HEHA:
    """The compiled model an episode walks: its patient and device on its ``terrain``."""
    terrain = spec.terrain
    return heha_for(spec.patient, terrain.slope_deg, spec.exoskeleton, terrain.friction)


def goal_function(spec: EpisodeSpec) -> Callable[[float], SwingGoal]:
    """Eq. (1)-(2) for the adaptive gait, or the fixed-step baseline."""
    if spec.fixed_step_m is not None:
        goal = fixed_step_goal(spec.fixed_step_m, spec.slope_deg)
        return lambda _z: goal
    return lambda z: swing_goal(spec.k, spec.t, z, spec.slope_deg)


def standing_pose(heha: HEHA, data: mujoco.MjData) -> tuple[float, float]:
    """Put the HEHA standing on the slope, feet together, crutches planted ahead.

    Returns the pelvis (x, z) the controller should hold while it settles.
    """
    geo = heha.geometry
    slope = heha.slope_rad
    model = heha.model
    mujoco.mj_resetData(model, data)
    # Ankle height above a flat foot on the slope, plus 2 mm so nothing starts in contact.
    ankle_z = (geo.ankle_height + 0.002) / math.cos(slope)
    pelvis = (0.02, ankle_z + math.sqrt((STANCE_REACH * geo.leg_length) ** 2 - 0.02**2))
    data.qpos[0:3] = [pelvis[0], 0.0, pelvis[1]]
    data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    for side in SIDES:
        legs = leg_ik(pelvis, (0.0, ankle_z), geo.thigh, geo.shank, 0.0)
        data.qpos[heha.qpos_adr[f"hip_{side}"]] = legs.hip
        data.qpos[heha.qpos_adr[f"knee_{side}"]] = legs.knee
        data.qpos[heha.qpos_adr[f"ankle_{side}"]] = -legs.hip + legs.knee + slope
        data.ctrl[heha.actuator[f"hip_{side}"]] = legs.hip
        data.ctrl[heha.actuator[f"knee_{side}"]] = legs.knee
        shoulder = (pelvis[0], pelvis[1] + geo.shoulder_z)
        tip_x = 0.45
        tip = (tip_x, heha.ground_height(tip_x) + 0.022 / math.cos(slope))
        pose = crutch_ik(shoulder, tip, 0.0, geo.crutch_splay)
        reach = pose.length - geo.crutch_rest_length
        data.qpos[heha.qpos_adr[f"shoulder_{side}"]] = pose.shoulder
        data.qpos[heha.qpos_adr[f"reach_{side}"]] = reach
        data.ctrl[heha.actuator[f"shoulder_{side}"]] = pose.shoulder
        data.ctrl[heha.actuator[f"reach_{side}"]] = reach
    mujoco.mj_forward(model, data)
    return pelvis


def run_episode(
    spec: EpisodeSpec, on_tick: Callable[[mujoco.MjData], None] | None = None
) -> EpisodeResult:
    """Walk ``spec.n_steps`` steps by physics and measure each (Sect. 3, eq. 7-8).

    ``on_tick``, if given, sees the simulation after every control tick of the steps.
    """
    heha = heha_of(spec)
    model = heha.model
    data = mujoco.MjData(model)
    dt = CONTROL_PERIOD_STEPS * model.opt.timestep
    pelvis = standing_pose(heha, data)
    controller = GaitController(
        heha,
        goal_function(spec),
        crutch_jitter_m=spec.crutch_jitter_m,
        rng=np.random.default_rng(spec.seed),
    )
    contacts = GroundContacts(heha)
    body_mass = heha.total_mass_kg
    weight_n = body_mass * GRAVITY

    # Settle on the slope before the first step, holding the start posture.
    controller.plan = StepPlan(
        index=-1, swing="r", stance="l", goal=SwingGoal(0.0, 0.0), pelvis_end=pelvis
    )
    controller.plant_all(read_sensors(heha, data))
    for _ in range(int(round(SETTLE_S / dt))):
        s = read_sensors(heha, data)
        controller.phase, controller.phase_time = Phase.SUPPORT, 0.0
        controller.tick(data, s, dt)
        mujoco.mj_step(model, data, nstep=CONTROL_PERIOD_STEPS)
    start_x = float(data.qpos[0])
    t0 = float(data.time)
    meter = EffortMeter(heha, dt)

    frames_t: list[float] = []
    frames_q: list[np.ndarray] = []
    frames_phase: list[int] = []
    frames_step: list[int] = []
    frames_force: list[tuple[float, float]] = []
    frames_com: list[np.ndarray] = []
    com_adr = heha.sensor_adr["com"]
    steps: list[StepMetrics] = []
    swing_paths: list[np.ndarray] = []
    fall: str | None = None
    fall_time: float | None = None
    tick_index = 0

    for index in range(spec.n_steps):
        s = read_sensors(heha, data)
        plan = controller.start_step(index, s)
        loads: list[float] = []
        pitches: list[float] = []
        scuff_s = 0.0
        step_start = float(data.time)
        step_x0, impulse0, work0 = float(data.qpos[0]), meter.impulse_n_s, meter.positive_work_j
        done = False
        touching: set[int] = set()
        last_touch = {side: -1.0 for side in SIDES}
        while not done:
            done = controller.tick(data, s, dt)
            mujoco.mj_step(model, data, nstep=CONTROL_PERIOD_STEPS)
            tick_index += 1
            if on_tick is not None:
                on_tick(data)
            s = read_sensors(heha, data)
            touching, bad_contact = contacts.read(model, data)
            for side in SIDES:
                if heha.foot_geoms[side] in touching:
                    last_touch[side] = float(data.time)
            loads.append(s.crutch_force["r"] + s.crutch_force["l"])
            meter.add(data, loads[-1])
            pitches.append(math.degrees(s.pitch))
            if (
                controller.phase == Phase.SWING
                and MID_SWING[0] * SWING_S <= controller.phase_time <= MID_SWING[1] * SWING_S
                and heha.foot_geoms[plan.swing] in touching
            ):
                scuff_s += dt
            if spec.record and tick_index % spec.record_every_ticks == 0:
                frames_t.append(float(data.time) - t0)
                frames_q.append(data.qpos.copy())
                frames_phase.append(int(controller.phase))
                frames_step.append(index)
                frames_force.append((s.crutch_force["r"], s.crutch_force["l"]))
                frames_com.append(data.sensordata[com_adr : com_adr + 3].copy())
            fall = fall_criterion(heha, data, s, bad_contact)
            if fall is not None:
                fall_time = float(data.time) - t0
                break
            if float(data.time) - step_start > 20.0:  # a controller bug, never a silent hang
                fall = "step did not finish"
                break
        if plan.swing_path is not None:
            swing_paths.append(plan.swing_path.x.copy())
        landing_error = float("nan")
        failure = fall
        foot_x = s.ankle[plan.swing][0]
        stance_x = controller.anchor[plan.stance][0]
        if fall is None:
            landing_error = abs(foot_x - plan.goal_xz[0])
            # Contacts flicker at rest; a foot is down if it touched in the last 0.1 s.
            feet_down = all(data.time - last_touch[side] <= 0.1 for side in SIDES)
            failure = step_failure(foot_x, stance_x, landing_error, feet_down)
        shortfall = (
            0.0
            if failure is None
            else landing_shortfall(foot_x, stance_x, stance_x + plan.goal.g_m)
        )
        load = float(np.mean(loads)) if loads else 0.0
        steps.append(
            StepMetrics(
                index=index,
                swing_side=plan.swing,
                stable=failure is None,
                crutch_load_n=load,
                crutch_load_bw=load / weight_n,
                pitch_variance_deg2=float(np.var(pitches)) if pitches else 0.0,
                z_com_m=plan.z_com_m,
                lean_m=plan.lean_m,
                g_m=plan.goal.g_m,
                h_m=plan.goal.h_m,
                duration_s=float(data.time) - step_start,
                landing_error_m=landing_error,
                shortfall_m=shortfall,
                swing_ground_contact_s=scuff_s,
                crutch_impulse_n_s=meter.impulse_n_s - impulse0,
                positive_work_j=meter.positive_work_j - work0,
                advance_m=float(data.qpos[0]) - step_x0,
                failure=failure,
            )
        )
        if failure is not None:
            if fall is None:
                fall, fall_time = failure, float(data.time) - t0
            break

    cost_inputs = [
        StepCostInput(
            st.stable,
            st.crutch_load_n,
            st.pitch_variance_deg2,
            st.shortfall_m,
            st.crutch_impulse_n_s,
            st.positive_work_j,
            st.advance_m,
        )
        for st in steps
    ]
    m = stable_steps(cost_inputs, spec.n_steps)
    costs = step_costs(cost_inputs, spec.n_steps, spec.weights, spec.cost_form, body_mass)
    motion = None
    if spec.record and frames_q:
        motion = Motion(
            t=np.array(frames_t),
            qpos=np.array(frames_q),
            phase=np.array(frames_phase, dtype=np.int8),
            step=np.array(frames_step, dtype=np.int16),
            crutch_force=np.array(frames_force),
            com=np.array(frames_com),
        )
    return EpisodeResult(
        spec=spec,
        steps=steps,
        m=m,
        cost=float(np.sum(costs)),
        step_costs=costs,
        fall=fall,
        fall_time_s=fall_time,
        body_mass_kg=body_mass,
        trunk_advance_m=float(data.qpos[0]) - start_x,
        sim_time_s=float(data.time) - t0,
        motion=motion,
        swing_paths=swing_paths,
        effort=meter.effort(),
    )
