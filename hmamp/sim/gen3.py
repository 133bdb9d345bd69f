"""Kinova Gen3 (7 DoF) figures, baked in from Kinova's GEN3_URDF_V12 description (BSD-3-Clause).

Copied once from ``shared/robots/kinova_gen3.json`` so that the package needs no data file at
run time. Units: m, rad, kg, kg*m^2, N*m, rad/s, rad/s^2. ``xyz``/``rpy`` give the child joint
frame in the parent link frame (URDF: roll-pitch-yaw about fixed X, Y, Z); inertias are about the
link's centre of mass in the link frame, ordered (ixx, iyy, izz, ixy, ixz, iyz).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class JointSpec(NamedTuple):
    name: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    limit: tuple[float, float] | None  # None: continuous joint
    effort: float  # torque limit, N*m
    mass: float  # child link mass, kg
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


BASE_MASS = 1.697
BASE_COM = (-0.000648, -0.000166, 0.084487)
BASE_INERTIA = (0.004622, 0.004495, 0.002079, 9e-06, 6e-05, 9e-06)

JOINTS = (
    JointSpec("joint_1", "shoulder_link", xyz=(0, 0, 0.15643), rpy=(3.1416, 0, 0), limit=None, effort=39.0, mass=1.3773, com=(-2.3e-05, -0.010364, -0.07336), inertia=(0.00457, 0.004831, 0.001409, 1e-06, 2e-06, 0.000448)),
    JointSpec("joint_2", "half_arm_1_link", xyz=(0, 0.005375, -0.12838), rpy=(1.5708, 0, 0), limit=(-2.41, 2.41), effort=39.0, mass=1.1636, com=(-4.4e-05, -0.09958, -0.013278), inertia=(0.011088, 0.001072, 0.011255, 5e-06, 0, -0.000691)),
    JointSpec("joint_3", "half_arm_2_link", xyz=(0, -0.21038, -0.006375), rpy=(-1.5708, 0, 0), limit=None, effort=39.0, mass=1.1636, com=(-4.4e-05, -0.006641, -0.117892), inertia=(0.010932, 0.011127, 0.001043, 0, -7e-06, 0.000606)),
    JointSpec("joint_4", "forearm_link", xyz=(0, 0.006375, -0.21038), rpy=(1.5708, 0, 0), limit=(-2.66, 2.66), effort=39.0, mass=0.9302, com=(-1.8e-05, -0.075478, -0.015006), inertia=(0.008147, 0.000631, 0.008316, -1e-06, 0, -0.0005)),
    JointSpec("joint_5", "spherical_wrist_1_link", xyz=(0, -0.20843, -0.006375), rpy=(-1.5708, 0, 0), limit=None, effort=9.0, mass=0.6781, com=(1e-06, -0.009432, -0.063883), inertia=(0.001596, 0.001607, 0.000399, 0, 0, 0.000256)),
    JointSpec("joint_6", "spherical_wrist_2_link", xyz=(0, 0.00017505, -0.10593), rpy=(1.5708, 0, 0), limit=(-2.23, 2.23), effort=9.0, mass=0.6781, com=(1e-06, -0.045483, -0.00965), inertia=(0.001641, 0.00041, 0.001641, 0, 0, -0.000278)),
    JointSpec("joint_7", "bracelet_link", xyz=(0, -0.10593, -0.00017505), rpy=(-1.5708, 0, 0), limit=None, effort=9.0, mass=0.5006, com=(-0.000281, -0.011402, -0.029798), inertia=(0.000587, 0.000369, 0.000609, 3e-06, 3e-06, 0.000118)),
)
# Tool flange (URDF end_effector_link) in the bracelet frame.
FLANGE_XYZ = (0.0, 0.0, -0.061525)
FLANGE_RPY = (3.14159265358979, 0.0, 0.0)

JOINT_NAMES = tuple(j.name for j in JOINTS)
# joint position limits, rad (-inf / inf: a continuous joint)
POSITION_LOWER = np.array([j.limit[0] if j.limit else -np.inf for j in JOINTS])
POSITION_UPPER = np.array([j.limit[1] if j.limit else np.inf for j in JOINTS])
TORQUE_LIMIT = np.array([j.effort for j in JOINTS])  # N*m
# The authors' simulated arm (kinova_hammer_isaacsim.xml): motor gears 100/80/70/20, the torque
# Isaac Gym allows their motors, and no joint velocity limit (EnvConfig.arm = "unlimited").
UNLIMITED_TORQUE = np.array([100.0, 100.0, 100.0, 100.0, 80.0, 70.0, 20.0])  # N*m
# Kinova's motion-planning limits (ros2_kortex MoveIt configuration).
VELOCITY_LIMIT = np.array([1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218])  # rad/s
ACCELERATION_LIMIT = np.full(7, 8.6)  # rad/s^2

# The HMAMP authors' hammering configuration: default pose and joint PD gains.
HOME_QPOS = np.array([0.0, 0.4, 3.14159265, -1.74159265, 0.0, -1.0, 1.57079633])  # rad
PAPER_KP = np.array([100.0, 100.0, 100.0, 100.0, 80.0, 70.0, 20.0])  # N*m/rad
PAPER_KD = np.array([0.3, 0.3, 0.3, 0.3, 0.2, 0.2, 0.1])  # N*m*s/rad
# Stiff, well-damped gains that track in MuJoCo (CALIBRATION.md): the default.
TRACKING_KP = np.array([400.0, 400.0, 400.0, 400.0, 150.0, 150.0, 60.0])
TRACKING_KD = np.array([40.0, 40.0, 40.0, 40.0, 10.0, 10.0, 4.0])

GRIPPER_MASS = 0.925  # Robotiq 2F-85, kg
GRIPPER_LENGTH = 0.15  # closed, flange to fingertips, m


def finite_or_none(values: np.ndarray) -> list[float | None]:
    """``values`` as plain floats, None where infinite (a continuous joint's limit, in JSON)."""
    return [float(v) if np.isfinite(v) else None for v in values]
