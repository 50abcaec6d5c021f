"""The four-phase crutch gait of the HEHA (Sect. 2.1.1): the exoskeleton and a scripted pilot.

Each step has the paper's four phases (Fig. 1):

1. **support**: both feet and both crutches down; the posture is held.
2. **transfer**: the pilot lifts the crutch on the stance side, swings it forward and plants
   it ``CRUTCH_LEAD_M`` ahead of the planned foot landing (the four-point crutch gait: right
   crutch, left foot, left crutch, right foot; the other crutch stays down, because with
   passive ankles the legs alone cannot hold the body's pitch while the feet are together).
   Then the exoskeleton moves the pelvis, both feet down, until the CoM is ``LEAN_M`` ahead
   of the stance ankle: onto the stance leg and towards the crutches; once the CoM is past
   the stance ankle the rear heel may rise on its toe, so the stance leg straightens. The
   swing is triggered by that lean, as walking exoskeletons trigger a step by the trunk's
   forward tilt.
3. **swing**: the swing ankle follows the DMP from where it is to the goal (g, h) of eq. (1)-(2)
   relative to the stance ankle, with Z_com measured at the start of the swing; inverse
   kinematics turns the path into hip and knee targets. The stance leg, nearly straight,
   carries the pelvis on by half the step along its arc over the stance ankle
   (``pelvis_plan.py``). The body rests on the stance leg (a passive ankle: a pin) and the
   crutches, whose push balances it (``crutch_pilot.py``).
4. **transition**: both feet down, the exoskeleton brings the CoM over the new front ankle,
   inside the support of both feet, where the next crutch can be lifted safely.

The paper's transfer and transition also shift the CoM sideways, onto the stance leg and back;
our HEHA has no hip ab/adduction (the paper's 8 active DOF have none either), so the crutches
give the lateral support and the CoM moves only in the sagittal plane.

Only the intent is scripted. Every joint is a servo with a force limit, the ankles are passive,
the crutch tips only push, and whether the HEHA keeps its balance, where the feet land and how
much the crutches carry is the physics' answer. What the controller reads each tick is
``sensing.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np

from exogait.models.crutch_pilot import (
    CRUTCH_LEAD_M,
    CRUTCH_MOVE_S,
    CrutchState,
    arm_push_n,
    intended_push_n,
    knee_lever_m,
    knee_relief_n,
    moving_crutch_targets,
    planted_crutch_pose,
    push_lever,
    reach_target_for_push,
    smooth,
)
from exogait.models.gait import SwingGoal
from exogait.models.gait_phases import (  # (re-exported: the episode and tests name them here)
    COM_SHIFT_S,
    CONTROL_PERIOD_STEPS,
    LANDING_DEPTH_M,
    LEAN_M,
    LEAN_TOLERANCE_M,
    MAX_FEEDFORWARD_RATE,
    SUPPORT_S,
    SWING_ADVANCE,
    SWING_S,
    SWING_TRIGGER_WAIT_S,
    TRANSITION_S,
    Phase,
    StepPlan,
    swing_dmp,
)
from exogait.models.heha import HEHA
from exogait.models.heha_actuators import KNEE_KP, KNEE_KV
from exogait.models.heha_geometry import SIDES
from exogait.models.ik import leg_ik
from exogait.models.pelvis_plan import (
    HEEL_RISE_MAX_RAD,
    HEEL_RISE_RATE_RAD_S,
    MAX_LEG_EXTENSION,
    STANCE_REACH,
    LegReach,
    circle_height,
    double_support_height,
    double_support_target,
    rear_ankle_target,
)
from exogait.models.sensing import Sensors

VAULT_RISE = 0.4
"""Fraction of the swing over which a stance leg that starts it bent straightens onto its arc."""
PELVIS_GAIN = 2.0
"""Outer-loop gain of the exoskeleton on the pelvis's forward place in double support
(dimensionless). There the pelvis is the apex of a slender triangle on the two ankles
(g ~ 0.09 m apart, legs ~0.85 m): its forward place moves about L/g = 10 times any difference
of the two legs' lengths, so the millimetres of knee sag under load shift it by centimetres;
commanding the plan plus twice its error triples the servos' hold on it. (Gain 1 was not
enough to walk 18 deg, 4 was no better than 2: found by trial.)"""
COM_RATE_FILTER_S = 0.03
"""Time constant of the low-pass on the CoM's sensed forward rate, s."""


class _JointNames(NamedTuple):
    hip: str
    knee: str
    shoulder: str
    reach: str


_NAMES = {side: _JointNames(*(f"{j}_{side}" for j in _JointNames._fields)) for side in SIDES}
"""Actuator names per side, made once: the controller looks them up every tick."""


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
        geo = self._geo = self.heha.geometry
        self._act = self.heha.actuator
        self._qadr = self.heha.qpos_adr
        self._target: dict[str, float] = {}
        self._previous: dict[str, float] = {}
        self._planned: set[str] = set()
        """Targets of this tick that follow the plan alone (no measured feedback): only these
        get velocity feedforward, which would cancel the damping of a measured quantity."""
        self._dt = CONTROL_PERIOD_STEPS * self.heha.model.opt.timestep
        self._reach = LegReach(
            geo.leg_length, 0.75 * geo.foot_length, geo.ankle_height, self.heha.slope_rad
        )
        patient = self.heha.patient
        self._mass_kg = self.heha.total_mass_kg
        self._max_push_n = patient.arm_push_fraction * patient.mass_kg * 9.81
        self._knee_limit_nm = self.heha.exoskeleton.knee_torque_nm
        self._intended_n = 0.0
        self._intended_tick = -1
        self._tick = 0
        self._com_rate = 0.0
        self._last_com_x: float | None = None
        self._rise_now = 0.0
        self._relief_n = 0.0
        self._relief_share_n = 0.0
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

    # -- what the controller senses each tick -------------------------------------------------

    def _sense(self, data: mujoco.MjData, s: Sensors, dt: float) -> None:
        """The CoM's forward rate, the heel rise allowed now and the knees' relief."""
        plan = self.plan
        if self._last_com_x is not None:
            rate = (s.com[0] - self._last_com_x) / dt
            self._com_rate += (rate - self._com_rate) * min(1.0, dt / COM_RATE_FILTER_S)
        self._last_com_x = s.com[0]
        # The rear heel may rise only once the CoM is past the front ankle: behind it, the
        # rear foot is what holds the body up (pelvis_plan.py).
        allowed = plan.heel_rise_rad if s.com[0] >= plan.front[0] else 0.0
        step = HEEL_RISE_RATE_RAD_S * dt
        self._rise_now = min(max(allowed, self._rise_now - step), self._rise_now + step)
        flat = self.phase != Phase.SWING and self._rise_now == 0.0
        self._relief_n = self._knees_relief_n(data) if flat else 0.0

    def _knees_relief_n(self, data: mujoco.MjData) -> float:
        """R (crutch_pilot.py): the load the knees cannot carry, from each knee servo's
        unclipped torque demand."""
        geo, qadr, dadr = self._geo, self._qadr, self.heha.dof_adr
        relief = 0.0
        for side in SIDES:
            name = _NAMES[side].knee
            q = float(data.qpos[qadr[name]])
            demand = KNEE_KP * (data.ctrl[self._act[name]] - q) - KNEE_KV * data.qvel[dadr[name]]
            lever = knee_lever_m(geo.thigh, geo.shank, q)
            relief += knee_relief_n(float(demand), self._knee_limit_nm, lever)
        return relief

    # -- targets -----------------------------------------------------------------------------

    def _leg_targets(
        self, side: str, hip: tuple[float, float], ankle: tuple[float, float], pitch: float
    ) -> None:
        """Hip and knee targets that put ``side``'s ankle at ``ankle`` from a hip at ``hip``."""
        angles = leg_ik(hip, ankle, self._geo.thigh, self._geo.shank, pitch, MAX_LEG_EXTENSION)
        names = _NAMES[side]
        self._target[names.hip] = angles.hip
        self._target[names.knee] = angles.knee

    def _double_support(self, s: Sensors, pelvis: tuple[float, float]) -> None:
        """Both legs place the pelvis at ``pelvis`` over the planted feet, trunk upright, with
        the outer loop on its forward place (``PELVIS_GAIN``); the rear heel rises where the
        plan allows it and the pelvis demands it."""
        plan = self.plan
        command = (pelvis[0] + PELVIS_GAIN * (pelvis[0] - s.pelvis[0]), pelvis[1])
        for side in SIDES:
            ankle = self.anchor[side]
            if side == plan.rear_side and self._rise_now > 0.0:
                ankle = rear_ankle_target(self._reach, pelvis, ankle, self._rise_now)
            self._leg_targets(side, command, ankle, 0.0)
            self._planned.update(_NAMES[side][:2])

    def _pivot(self) -> tuple[float, float]:
        """The ankle the body turns about: the stance ankle in swing, else the front one."""
        if self.phase == Phase.SWING:
            return self.anchor[self.plan.stance]
        return max(self.anchor.values())

    def _intended_push(self, s: Sensors, pelvis: tuple[float, float]) -> float:
        """The arms' intended push for this tick (crutch_pilot.py), computed once a tick."""
        if self._intended_tick != self._tick:
            pivot = self._pivot()
            planted = [sd for sd in SIDES if self.crutches[sd].planted]
            levers = sum(push_lever(s.tip[sd], s.shoulder[sd], pivot) for sd in planted)
            com = (s.com[0] - s.pelvis[0] + pelvis[0], s.com[1] - s.pelvis[1] + pelvis[1])
            error = s.pelvis[0] - pelvis[0]
            self._intended_n = intended_push_n(
                self._mass_kg, com, pivot, error, self._com_rate, levers
            )
            self._relief_share_n = self._relief_n / max(len(planted), 1)
            self._intended_tick = self._tick
        return self._intended_n

    def _crutch_planted(self, s: Sensors, side: str, pelvis: tuple[float, float]) -> None:
        """Targets of a planted crutch towards the planned ``pelvis``: the shoulder points it
        from the planned shoulder at its tip, the arm pushes by the arm law."""
        names = _NAMES[side]
        shoulder, length = planted_crutch_pose(self._geo, self.crutches[side], pelvis)
        self._target[names.shoulder] = shoulder
        self._planned.add(names.shoulder)
        stretch = length - self._geo.crutch_rest_length - s.reach[side]
        intended = self._intended_push(s, pelvis)
        push = arm_push_n(intended, self._relief_share_n, stretch, self._max_push_n)
        self._target[names.reach] = reach_target_for_push(s.reach[side], push)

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
        self.plan.front = max(self.anchor.values())
        return self.plan

    def _begin_transfer(self, s: Sensors) -> None:
        """Aim the stance-side crutch ahead of the planned landing (eq. 1 at the current CoM)."""
        plan = self.plan
        for side in SIDES:  # both feet as they are: a foot that slid is held where it is
            self.anchor[side] = s.ankle[side]
        st = self.anchor[plan.stance]
        jitter = self.rng.normal(0.0, self.crutch_jitter_m) if self.crutch_jitter_m else 0.0
        x = st[0] + max(plan.goal.g_m, 0.0) + CRUTCH_LEAD_M + jitter
        # Four-point gait: the crutch on the stance side moves, then the other leg swings.
        c = self.crutches[plan.stance]
        c.planted = False
        c.start_shoulder = s.shoulder_angle[plan.stance]
        c.hold_reach = s.reach[plan.stance]
        c.target_tip = (x, self.heha.ground_height(x) + 0.005)

    def _begin_shift(
        self,
        s: Sensors,
        com_target_x: float,
        front: tuple[float, float],
        rear: tuple[float, float],
        rear_side: str,
        heel_rise_rad: float,
    ) -> None:
        """Plan a double-support pelvis move that brings the CoM to ``com_target_x`` (m)."""
        plan = self.plan
        plan.front, plan.rear = front, rear
        plan.rear_side, plan.heel_rise_rad = rear_side, heel_rise_rad
        x_end = com_target_x - (s.com[0] - s.pelvis[0])
        plan.pelvis_start = s.pelvis
        plan.pelvis_end = (
            x_end,
            double_support_target(self._reach, x_end, front, rear, heel_rise_rad),
        )

    def _double_support_path(self, w: float) -> tuple[float, float]:
        """The planned pelvis at fraction ``w`` of a double-support move, within both legs'
        reach at every point."""
        plan = self.plan
        p0, p1 = plan.pelvis_start, plan.pelvis_end
        x = p0[0] + w * (p1[0] - p0[0])
        z = p0[1] + w * (p1[1] - p0[1])
        return x, double_support_height(self._reach, x, plan.front, plan.rear, z, self._rise_now)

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

    def _swing_pelvis(self, t: float) -> tuple[float, float]:
        """The stance leg carries the pelvis on along its arc over the stance ankle."""
        plan = self.plan
        p0 = plan.pelvis_end
        x = p0[0] + smooth(t / SWING_S) * SWING_ADVANCE * max(plan.goal.g_m, 0.0)
        arc = circle_height(x, self.anchor[plan.stance], STANCE_REACH * self._geo.leg_length)
        return x, p0[1] + smooth(t / (VAULT_RISE * SWING_S)) * (arc - p0[1])

    def tick(self, data: mujoco.MjData, s: Sensors, dt: float) -> bool:
        """Set the actuator targets for one control tick; True once the step has finished."""
        plan = self.plan
        t = self.phase_time
        self._tick += 1
        self._sense(data, s, dt)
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
                    self._begin_shift(
                        s,
                        max(st[0] + LEAN_M, s.com[0]),
                        st,
                        self.anchor[plan.swing],
                        plan.swing,
                        HEEL_RISE_MAX_RAD,
                    )
            else:
                pelvis = self._double_support_path(smooth((t - CRUTCH_MOVE_S) / COM_SHIFT_S))
                self._double_support(s, pelvis)
                for side in SIDES:
                    self._crutch_planted(s, side, pelvis)
                leaned = s.com[0] >= self.anchor[plan.stance][0] + LEAN_M - LEAN_TOLERANCE_M
                waited = t >= CRUTCH_MOVE_S + COM_SHIFT_S + SWING_TRIGGER_WAIT_S
                if t >= CRUTCH_MOVE_S + COM_SHIFT_S and (leaned or waited):
                    self._begin_swing(s)
                    self.phase, t = Phase.SWING, 0.0
        elif self.phase == Phase.SWING:
            target = plan.swing_path.at(t)
            pelvis = self._swing_pelvis(t)
            self._leg_targets(plan.stance, pelvis, self.anchor[plan.stance], 0.0)
            self._leg_targets(plan.swing, s.pelvis, (float(target[0]), float(target[1])), s.pitch)
            for side in SIDES:
                self._crutch_planted(s, side, pelvis)
            if t >= SWING_S:
                for side in SIDES:  # both feet as they are now
                    self.anchor[side] = s.ankle[side]
                front, rear = self.anchor[plan.swing], self.anchor[plan.stance]
                # Rear foot flat: the CoM comes back over the front ankle, between the feet.
                self._begin_shift(s, front[0], front, rear, plan.stance, 0.0)
                self.phase, t = Phase.TRANSITION, 0.0
        else:
            pelvis = self._double_support_path(smooth(t / TRANSITION_S))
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
