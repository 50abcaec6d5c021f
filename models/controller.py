"""The four-phase crutch gait of the HEHA (Sect. 2.1.1): the exoskeleton and a scripted pilot.

Each step has the paper's four phases (Fig. 1):

1. **support**: both feet and both crutches down; the posture is held.
2. **transfer**: the pilot lifts the crutch on the stance side, swings it forward and plants
   it ``CRUTCH_LEAD_M`` ahead of the planned foot landing (the four-point crutch gait: right
   crutch, left foot, left crutch, right foot; the other crutch stays down, because with
   passive ankles the legs alone cannot hold the body's pitch while the feet are together).
   Then the exoskeleton moves the pelvis, both feet down, until the CoM is ``LEAN_M`` ahead
   of the stance ankle: onto the stance leg and towards the crutches. The swing is triggered
   by that lean, as walking exoskeletons trigger a step by the trunk's forward tilt.
3. **swing**: the swing ankle follows the DMP from where it is to the goal (g, h) of eq. (1)-(2)
   relative to the stance ankle, with Z_com measured at the start of the swing; inverse
   kinematics turns the path into hip and knee targets. The stance leg carries the pelvis on
   by half the step. The body rests on the stance leg (a passive ankle: a pin) and the crutches.
4. **transition**: both feet down, the exoskeleton brings the CoM over the new front ankle,
   inside the support of both feet, where the next crutch can be lifted safely.

The paper's transfer and transition also shift the CoM sideways, onto the stance leg and back;
our HEHA has no hip ab/adduction (the paper's 8 active DOF have none either), so the crutches
give the lateral support and the CoM moves only in the sagittal plane.

Only the intent is scripted. Every joint is a servo with a force limit, the ankles are passive,
the crutch tips only push, and whether the HEHA keeps its balance, where the feet land and how
much the crutches carry is the physics' answer. How the pilot handles the crutches is
``crutch_pilot.py``; what the controller reads each tick is ``sensing.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from functools import lru_cache
from typing import NamedTuple

import mujoco
import numpy as np

from exogait.models.crutch_pilot import (
    CRUTCH_LEAD_M,
    CRUTCH_MOVE_S,
    CrutchState,
    moving_crutch_targets,
    planted_crutch_targets,
    smooth,
)
from exogait.models.dmp import DMP, DMPTrajectory
from exogait.models.gait import SwingGoal, demo_swing_trajectory
from exogait.models.heha import HEHA
from exogait.models.heha_geometry import SIDES
from exogait.models.ik import leg_ik
from exogait.models.sensing import Sensors

CONTROL_PERIOD_STEPS = 5
"""Physics steps per control tick: 5 x 2 ms, a 100 Hz controller as exoskeletons run."""
MAX_FEEDFORWARD_RATE = 2.0
"""Clamp on the fed-forward target rate (rad/s or m/s): a target that jumps is not a motion."""

# Phase durations, seconds. A slow crutch gait: about 3 s a step.
SUPPORT_S = 0.2
COM_SHIFT_S = 0.5
SWING_TRIGGER_WAIT_S = 0.5
"""Longest wait for the lean after the CoM shift; then the swing starts regardless."""
SWING_S = 1.0
TRANSITION_S = 0.8

SWING_CLEARANCE_M = 0.065
"""Peak lift of the demonstration swing the DMP is fitted to."""
SWING_PEAK_FRACTION = 0.45
SWING_ADVANCE = 0.5
"""Fraction of the step (g, h) by which the stance leg carries the pelvis on during the swing."""
LANDING_DEPTH_M = 0.01
"""The DMP goal sits this far below the surface, so the foot lands with some load."""

LEAN_M = 0.08
"""The CoM is moved this far ahead of the stance ankle before the swing. With the crutch
tips about 0.35 m to each side, the single-support triangle (stance foot and both tips)
only contains the CoM when it is several centimetres ahead of the stance ankle."""
LEAN_TOLERANCE_M = 0.01
STANCE_KNEE_FLEX = 0.97
"""Pelvis height over the ankle as a fraction of leg length, the knees slightly bent."""
MAX_LEG_EXTENSION = 0.985
PELVIS_REACH = 0.98
"""The pelvis stays within this fraction of leg length of every planted ankle."""


class _JointNames(NamedTuple):
    hip: str
    knee: str
    shoulder: str
    reach: str


_NAMES = {side: _JointNames(*(f"{j}_{side}" for j in _JointNames._fields)) for side in SIDES}
"""Actuator names per side, made once: the controller looks them up every tick."""


class Phase(IntEnum):
    """The four phases of a step (Fig. 1)."""

    SUPPORT = 0
    TRANSFER = 1
    SWING = 2
    TRANSITION = 3


@lru_cache(maxsize=1)
def swing_dmp() -> DMP:
    """The DMP of the swing ankle, fitted once to the demonstration swing (x, z)."""
    t, xz = demo_swing_trajectory(clearance_m=SWING_CLEARANCE_M, peak_fraction=SWING_PEAK_FRACTION)
    return DMP.from_demonstration(t, xz)


@dataclass
class StepPlan:
    """What the controller decided for the current step."""

    index: int
    swing: str
    stance: str
    goal: SwingGoal
    z_com_m: float = float("nan")
    swing_path: DMPTrajectory | None = None
    goal_xz: tuple[float, float] = (0.0, 0.0)
    pelvis_start: tuple[float, float] = (0.0, 0.0)
    pelvis_end: tuple[float, float] = (0.0, 0.0)
    lean_m: float = float("nan")
    """How far (m) the CoM was ahead of the stance ankle when the swing started."""


@dataclass
class GaitController:
    """Drives the HEHA through steps of the four-phase gait.

    ``goal_of(z_com_m)`` gives the swing goal for a CoM height at swing start: eq. (1)-(2) for
    the adaptive gait, a constant for the fixed-step baseline.
    """

    heha: HEHA
    goal_of: Callable[[float], SwingGoal]
    crutch_jitter_m: float = 0.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    crutches: dict[str, CrutchState] = field(default_factory=dict)
    anchor: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Where each foot was planted (x, z): the plan of a step is laid out from these."""
    plan: StepPlan | None = None
    phase: Phase = Phase.SUPPORT
    phase_time: float = 0.0

    def __post_init__(self) -> None:
        self.crutches = {side: CrutchState() for side in SIDES}
        self._dmp = swing_dmp()
        self._geo = self.heha.geometry
        self._act = self.heha.actuator
        self._qadr = self.heha.qpos_adr
        self._target: dict[str, float] = {}
        self._previous: dict[str, float] = {}
        self._planned: set[str] = set()
        """Targets of this tick that follow the plan alone (no measured feedback): only these
        get velocity feedforward, which would cancel the damping of a measured quantity."""
        self._dt = CONTROL_PERIOD_STEPS * self.heha.model.opt.timestep
        model = self.heha.model
        # A MuJoCo position servo damps the joint's velocity, not its error: feeding the
        # target's rate forward (ctrl = target + kv/kp * rate) makes it a true PD on the
        # error, so a planned motion is not held back by the servos' own damping.
        self._lead_s = {
            name: float(-model.actuator_biasprm[i, 2] / model.actuator_gainprm[i, 0])
            for name, i in self._act.items()
        }

    def _apply(self, data: mujoco.MjData) -> None:
        """Write the targets of this tick to the actuators, with velocity feedforward."""
        ctrl = data.ctrl
        previous, planned, dt = self._previous, self._planned, self._dt
        for name, target in self._target.items():
            lead = 0.0
            if name in planned:
                rate = (target - previous.get(name, target)) / dt
                rate = min(max(rate, -MAX_FEEDFORWARD_RATE), MAX_FEEDFORWARD_RATE)
                lead = self._lead_s[name] * rate
            ctrl[self._act[name]] = target + lead
            previous[name] = target
        planned.clear()

    def plant_all(self, s: Sensors) -> None:
        """Take feet and crutches as planted where they are now (the start of an episode)."""
        for side in SIDES:
            self.anchor[side] = s.ankle[side]
            self.crutches[side].planted = True
            self.crutches[side].tip = s.tip[side]

    # -- targets -----------------------------------------------------------------------------

    def _leg_targets(
        self, side: str, hip: tuple[float, float], ankle: tuple[float, float], pitch: float
    ) -> None:
        """Hip and knee targets that put ``side``'s ankle at ``ankle`` from a hip at ``hip``."""
        angles = leg_ik(hip, ankle, self._geo.thigh, self._geo.shank, pitch, MAX_LEG_EXTENSION)
        names = _NAMES[side]
        self._target[names.hip] = angles.hip
        self._target[names.knee] = angles.knee

    def _pelvis_height(self, x: float, ankles: list[tuple[float, float]], ref_z: float) -> float:
        """Standing height over ``ref_z``, lowered where a planted ankle would be out of reach."""
        z = ref_z + STANCE_KNEE_FLEX * self._geo.leg_length
        limit = PELVIS_REACH * self._geo.leg_length
        for ax, az in ankles:
            dx = x - ax
            if abs(dx) < limit:
                z = min(z, az + math.sqrt(limit * limit - dx * dx))
        return z

    def _double_support(self, s: Sensors, pelvis: tuple[float, float]) -> None:
        """Both legs place the pelvis at ``pelvis`` over the feet where they are, trunk upright."""
        for side in SIDES:
            self._leg_targets(side, pelvis, s.ankle[side], 0.0)
            self._planned.update(_NAMES[side][:2])

    def _crutch_planted(self, s: Sensors, side: str, pelvis: tuple[float, float]) -> None:
        """Targets of a planted crutch towards the planned pelvis (``crutch_pilot.py``)."""
        shoulder, reach, reach_planned = planted_crutch_targets(
            self._geo, self.crutches[side], s.reach[side], pelvis
        )
        names = _NAMES[side]
        self._target[names.shoulder] = shoulder
        self._planned.add(names.shoulder)
        if reach_planned:
            self._planned.add(names.reach)
        self._target[names.reach] = reach

    def _crutch_move(self, s: Sensors, side: str, t: float) -> None:
        """Targets of the crutch the pilot is moving, ``t`` s into the move."""
        names = _NAMES[side]
        self._target[names.shoulder], self._target[names.reach] = moving_crutch_targets(
            self._geo, self.crutches[side], s, side, t
        )

    # -- phases ------------------------------------------------------------------------------

    def start_step(self, index: int, s: Sensors) -> StepPlan:
        """Plan step ``index``: the leg behind swings (the right leg on the first step)."""
        behind = "r" if s.ankle["r"][0] < s.ankle["l"][0] else "l"
        swing = "r" if index == 0 else behind
        stance = "l" if swing == "r" else "r"
        z_com = s.com[1] - self.anchor[stance][1]
        goal = self.goal_of(z_com)
        self.plan = StepPlan(index=index, swing=swing, stance=stance, goal=goal, z_com_m=z_com)
        self.phase, self.phase_time = Phase.SUPPORT, 0.0
        self.plan.pelvis_start = self.plan.pelvis_end = s.pelvis
        return self.plan

    def _begin_transfer(self, s: Sensors) -> None:
        """Aim the stance-side crutch ahead of the planned landing (eq. 1 at the current CoM)."""
        plan = self.plan
        st = self.anchor[plan.stance]
        jitter = self.rng.normal(0.0, self.crutch_jitter_m) if self.crutch_jitter_m else 0.0
        x = st[0] + max(plan.goal.g_m, 0.0) + CRUTCH_LEAD_M + jitter
        # Four-point gait: the crutch on the stance side moves, then the other leg swings.
        c = self.crutches[plan.stance]
        c.planted = False
        c.start_shoulder = s.shoulder_angle[plan.stance]
        c.hold_reach = s.reach[plan.stance]
        c.target_tip = (x, self.heha.ground_height(x) + 0.005)

    def _begin_shift(self, s: Sensors, com_target_x: float, ref_z: float) -> None:
        """Plan a pelvis move that brings the CoM to ``com_target_x`` (m), at standing height."""
        plan = self.plan
        offset = s.com[0] - s.pelvis[0]
        x_end = com_target_x - offset
        ankles = [self.anchor[side] for side in SIDES]
        plan.pelvis_start = s.pelvis
        plan.pelvis_end = (x_end, self._pelvis_height(x_end, ankles, ref_z))

    def _begin_swing(self, s: Sensors) -> None:
        """The goal of eq. (1)-(2) from Z_com now, and the DMP path of the swing ankle to it."""
        plan = self.plan
        st = self.anchor[plan.stance]
        plan.z_com_m = s.com[1] - st[1]
        plan.lean_m = s.com[0] - st[0]
        plan.goal = self.goal_of(plan.z_com_m)
        plan.goal_xz = (st[0] + plan.goal.g_m, st[1] + plan.goal.h_m - LANDING_DEPTH_M)
        plan.swing_path = self._dmp.rollout(
            x0=s.ankle[plan.swing], goal=plan.goal_xz, duration_s=SWING_S, dt=0.01
        )

    def tick(self, data: mujoco.MjData, s: Sensors, dt: float) -> bool:
        """Set the actuator targets for one control tick; True once the step has finished."""
        plan = self.plan
        t = self.phase_time
        if self.phase == Phase.SUPPORT:
            self._double_support(s, plan.pelvis_end)
            for side in SIDES:
                self._crutch_planted(s, side, plan.pelvis_end)
            if t >= SUPPORT_S:
                self._begin_transfer(s)
                self.phase, t = Phase.TRANSFER, 0.0
        elif self.phase == Phase.TRANSFER:
            if t < CRUTCH_MOVE_S:
                self._double_support(s, plan.pelvis_end)
                for side in SIDES:
                    if self.crutches[side].planted:
                        self._crutch_planted(s, side, plan.pelvis_end)
                    else:
                        self._crutch_move(s, side, t)
                if t + dt >= CRUTCH_MOVE_S:
                    # From now on the moved crutch is the pilot's to hold, touching or not;
                    # the arm's minimum push brings a tip that stopped short down.
                    moved = self.crutches[plan.stance]
                    if not moved.planted:
                        moved.planted, moved.tip = True, s.tip[plan.stance]
                    st = self.anchor[plan.stance]
                    # Never back: a CoM already past the lean point stays where it is.
                    self._begin_shift(s, max(st[0] + LEAN_M, s.com[0]), st[1])
            else:
                w = smooth((t - CRUTCH_MOVE_S) / COM_SHIFT_S)
                p0, p1 = plan.pelvis_start, plan.pelvis_end
                pelvis = (p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1]))
                self._double_support(s, pelvis)
                for side in SIDES:
                    self._crutch_planted(s, side, pelvis)
                st_x = self.anchor[plan.stance][0]
                leaned = s.com[0] >= st_x + LEAN_M - LEAN_TOLERANCE_M
                waited = t >= CRUTCH_MOVE_S + COM_SHIFT_S + SWING_TRIGGER_WAIT_S
                if t >= CRUTCH_MOVE_S + COM_SHIFT_S and (leaned or waited):
                    self._begin_swing(s)
                    self.phase, t = Phase.SWING, 0.0
        elif self.phase == Phase.SWING:
            target = plan.swing_path.at(t)
            w = smooth(t / SWING_S)
            p0 = plan.pelvis_end
            pelvis = (
                p0[0] + w * SWING_ADVANCE * max(plan.goal.g_m, 0.0),
                p0[1] + w * SWING_ADVANCE * max(plan.goal.h_m, 0.0),
            )
            self._leg_targets(plan.stance, pelvis, s.ankle[plan.stance], 0.0)
            self._leg_targets(plan.swing, s.pelvis, (float(target[0]), float(target[1])), s.pitch)
            for side in SIDES:
                self._crutch_planted(s, side, pelvis)
            if t >= SWING_S:
                self.anchor[plan.swing] = s.ankle[plan.swing]
                front_x = max(self.anchor["r"][0], self.anchor["l"][0])
                top_z = max(self.anchor["r"][1], self.anchor["l"][1])
                self._begin_shift(s, front_x, top_z)
                self.phase, t = Phase.TRANSITION, 0.0
        else:
            w = smooth(t / TRANSITION_S)
            p0, p1 = plan.pelvis_start, plan.pelvis_end
            pelvis = (p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1]))
            self._double_support(s, pelvis)
            for side in SIDES:
                self._crutch_planted(s, side, pelvis)
            if t >= TRANSITION_S:
                self.phase_time = t
                self._apply(data)
                return True
        self.phase_time = t + dt
        self._apply(data)
        return False
