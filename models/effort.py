"""What an episode asks of the exoskeleton's motors and of the patient's arms.

Measured every control tick over the steps (not the settling before them), from the actuator
forces MuJoCo applied (``data.actuator_force``: a servo's force is already clipped to its
``forcerange``, so a peak never exceeds the device's limit) and the crutch tips' normal forces:

- ``peak_torque_nm[j]``: max |tau| of joint j (hip, knee) over both legs and every tick, N m;
- ``rms_torque_nm[j]``: sqrt(mean tau^2) of joint j over both legs and every tick, N m;
- ``crutch_impulse_n_s``: integral of the two tips' normal forces over time, N s;
- ``peak_arm_push_n``: the largest push of one arm along its crutch (the reach actuator's
  force, positive into the ground), N;
- ``positive_work_j``: the exoskeleton motors' positive mechanical work, the integral over
  time of max(tau omega, 0) summed over the hips and knees of both legs, J (what the battery
  must at least supply; work the motors absorb is not credited back).

Divided by the distance walked and by weights in ``EpisodeResult`` (per metre, per body weight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from exogait.models.heha import HEHA
from exogait.models.heha_geometry import SIDES

JOINTS = ("hip", "knee")


@dataclass(frozen=True)
class Effort:
    """The exoskeleton's and the arms' effort over an episode's steps (module docstring)."""

    peak_torque_nm: dict[str, float]
    rms_torque_nm: dict[str, float]
    crutch_impulse_n_s: float
    peak_arm_push_n: float
    positive_work_j: float


class EffortMeter:
    """Accumulates ``Effort`` tick by tick: ``add`` after each control tick's physics."""

    def __init__(self, heha: HEHA, dt: float) -> None:
        self._dt = dt
        self._legs = {j: tuple(heha.actuator[f"{j}_{side}"] for side in SIDES) for j in JOINTS}
        self._reach = tuple(heha.actuator[f"reach_{side}"] for side in SIDES)
        self._peak = dict.fromkeys(JOINTS, 0.0)
        self._square_sum = dict.fromkeys(JOINTS, 0.0)
        self._ticks = 0
        self._impulse = 0.0
        self._push = 0.0
        self._work = 0.0

    def add(self, data: mujoco.MjData, crutch_force_n: float) -> None:
        """One control tick: the actuators' forces now and the tips' summed normal force (N)."""
        # Plain floats: numpy's per-call overhead on eight numbers was 15 % of an episode.
        force = data.actuator_force.tolist()
        velocity = data.actuator_velocity.tolist()
        power = 0.0
        for joint, index in self._legs.items():
            for i in index:
                tau = force[i]
                self._square_sum[joint] += tau * tau
                if abs(tau) > self._peak[joint]:
                    self._peak[joint] = abs(tau)
                p = tau * velocity[i]
                if p > 0.0:
                    power += p
        # one sample per tick, as the impulse: the tick's power held over the tick
        self._work += power * self._dt
        for i in self._reach:
            self._push = max(self._push, force[i])
        self._impulse += crutch_force_n * self._dt
        self._ticks += 1

    @property
    def impulse_n_s(self) -> float:
        """The crutch impulse so far, N s (a step's is the difference over the step)."""
        return self._impulse

    @property
    def positive_work_j(self) -> float:
        """The motors' positive work so far, J."""
        return self._work

    def effort(self) -> Effort:
        samples = max(self._ticks * len(SIDES), 1)
        return Effort(
            peak_torque_nm=dict(self._peak),
            rms_torque_nm={j: math.sqrt(self._square_sum[j] / samples) for j in JOINTS},
            crutch_impulse_n_s=self._impulse,
            peak_arm_push_n=max(self._push, 0.0),
            positive_work_j=self._work,
        )
