"""The four-phase gait controller on its own: the swing DMP, the step plan, one tick."""

import math

import mujoco
import numpy as np
import pytest

from exogait.models.controller import GaitController
from exogait.models.episode import heha_for, standing_pose
from exogait.models.gait import SwingGoal
from exogait.models.gait_phases import (
    CONTROL_PERIOD_STEPS,
    SUPPORT_S,
    SWING_CLEARANCE_M,
    SWING_S,
    Phase,
    swing_dmp,
)
from exogait.models.patient import Patient
from exogait.models.sensing import read_sensors


def test_the_swing_dmp_is_fitted_once_and_keeps_its_clearance() -> None:
    assert swing_dmp() is swing_dmp()
    # As the controller rolls it out: dt = 10 ms over the swing, to a level and a raised goal.
    for h in (0.0, 0.04):
        path = swing_dmp().rollout(x0=[0.0, 0.0], goal=[0.2, h], duration_s=SWING_S, dt=0.01)
        assert np.linalg.norm(path.x[-1] - [0.2, h]) <= 1e-3  # m
        # The lift rides on the goal height: the clearance above it is the demo's, to 2 mm.
        assert path.x[:, 1].max() - h == pytest.approx(SWING_CLEARANCE_M, abs=2e-3)


def test_a_step_plan_and_the_ticks_of_support() -> None:
    heha = heha_for(Patient(), 6.0)
    data = mujoco.MjData(heha.model)
    standing_pose(heha, data)
    goals: list[float] = []
    controller = GaitController(heha, lambda z: goals.append(z) or SwingGoal(0.1, 0.01))
    s = read_sensors(heha, data)
    controller.plant_all(s)
    plan = controller.start_step(0, s)
    assert (plan.swing, plan.stance) == ("r", "l")  # the right leg swings first
    assert goals == [plan.z_com_m] and 0.7 < plan.z_com_m < 1.0
    dt = CONTROL_PERIOD_STEPS * heha.model.opt.timestep
    data.ctrl[:] = math.nan
    ticks = 0
    while controller.phase == Phase.SUPPORT:
        assert not controller.tick(data, s, dt)
        ticks += 1
    assert SUPPORT_S / dt <= ticks <= SUPPORT_S / dt + 2 and controller.phase == Phase.TRANSFER
    assert np.all(np.isfinite(data.ctrl))  # every actuator got a target
    assert not controller.crutches["l"].planted  # the stance side's crutch moves first
    assert controller.crutches["r"].planted
