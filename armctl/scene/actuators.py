"""How one Dynamixel servo model behaves in MuJoCo: gain, losses and limit of its position actuator.

Everything follows from two ratings of the servo model, its stall torque tau_s [N m] and
no-load speed w0 [rad/s], read from `armctl.dynamixel.table` (never written twice):

- force range +-tau_s: the servo cannot push harder than its stall torque;
- damping b = tau_s / w0 [N m s/rad]: the back-EMF of a voltage-driven DC motor seen through
  its gearbox. With the force clamped at tau_s the joint then tops out at w0, so the linear
  torque-speed curve tau = tau_s (1 - w / w0) of the datasheet comes out of the model;
- kp = tau_s / SATURATION_ERROR [N m/rad]: the position error at which the servo's P term
  saturates;
- armature = b * MOTOR_TIME_CONSTANT [kg m^2]: rotor inertia reflected through the gears;
- frictionloss = FRICTION_FRACTION * tau_s [N m]: dry gear friction.

The three constants are calibrated on MuJoCo Menagerie's fitted Dynamixel arms
(google-deepmind/mujoco_menagerie), whose values are quoted next to each constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from armctl.errors import HardwareError
from armctl.dynamixel.table import MODELS_BY_NAME

# Position error [rad] at which kp * error reaches the stall torque. Menagerie's aloha/aloha.xml
# (ViperX 300 S, system-identified) has kp 37 on wrist_angle (XM430-W350, 4.1 N m -> 0.111 rad),
# kp 78 on forearm_roll (XM540-W270, 10.6 N m -> 0.136 rad), kp 265 / 227 on the doubled-XM540
# shoulder / elbow (21.2 N m -> 0.080 / 0.093 rad) and kp 10.4 on wrist_rotate (XL430-W250,
# 1.5 N m -> 0.144 rad); trossen_wx250s/wx250s.xml uses kp 50 throughout. Median: 0.11 rad.
SATURATION_ERROR = 0.11

# armature / damping [s], the mechanical time constant of the geared coreless motor. For the
# XM430-W350 (b = 4.1 / 4.8 = 0.85 N m s/rad) it gives armature 0.0085 kg m^2, as Menagerie's
# aloha wrist_angle (armature 0.008) and near dynamixel_2r/dynamixel_2r.xml (armature 0.005).
MOTOR_TIME_CONSTANT = 0.01

# frictionloss / stall torque. Menagerie: trossen wx250s and dynamixel_2r use frictionloss 0.1
# N m on XM430 / MX-class servos (4.1 N m -> 0.024); aloha's elbow 1.15 N m on 21.2 N m (0.054).
FRICTION_FRACTION = 0.025


@dataclass(frozen=True)
class ServoDynamics:
    """The MuJoCo parameters of one servo model, derived from its ratings (see module doc)."""

    model: str  # e.g. "XM430-W350"
    stall_torque: float  # [N m]
    no_load_speed: float  # [rad/s]
    mass: float  # [kg]

    def __post_init__(self):
        for field, value in (("stall_torque", self.stall_torque), ("no_load_speed", self.no_load_speed),
                             ("mass", self.mass)):
            if not (math.isfinite(value) and value > 0):
                raise HardwareError(f"servo {self.model}: {field} must be a positive number, got {value!r}")

    @property
    def kp(self) -> float:
        """Position gain [N m/rad]."""
        return self.stall_torque / SATURATION_ERROR

    @property
    def damping(self) -> float:
        """Joint damping [N m s/rad]."""
        return self.stall_torque / self.no_load_speed

    @property
    def armature(self) -> float:
        """Reflected rotor inertia [kg m^2]."""
        return self.damping * MOTOR_TIME_CONSTANT

    @property
    def frictionloss(self) -> float:
        """Dry friction torque [N m]."""
        return FRICTION_FRACTION * self.stall_torque

    @property
    def force_limit(self) -> float:
        """Largest actuator torque magnitude [N m]."""
        return self.stall_torque


def servo_dynamics(model_name: str) -> ServoDynamics:
    """The dynamics of the servo model named `model_name` (e.g. "XM430-W350")."""
    try:
        entry = MODELS_BY_NAME[model_name]
    except KeyError:
        known = ", ".join(sorted(MODELS_BY_NAME))
        raise HardwareError(f"no dynamics for servo model {model_name!r}; known models: {known}") from None
    return ServoDynamics(model_name, float(entry.stall_torque), float(entry.max_velocity), float(entry.mass))
