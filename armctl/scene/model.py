"""The MuJoCo model of an arm, generated from its `ArmSpec` so simulation and kinematics agree.

Frames: link i is the body that joint i moves. Its frame sits at the joint's `origin` in the
parent link's frame and is not rotated, so at zero angles every link frame is parallel to the
world frame (z up, gravity -z); the arm's base frame is the world frame. Names: joints,
actuators and joint sites carry the arm file's joint names; bodies are ``link_name(joint)``;
the tool point is the site ``TOOL_SITE``.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from armctl.config.arm import ArmSpec
from armctl.errors import HardwareError, ShapeError
from armctl.scene.actuators import ServoDynamics, servo_dynamics
from armctl.resources import data_dir

TOOL_SITE = "tool"
SCENE_FILE = "scene.xml"
DEFAULT_TIMESTEP = 0.002  # [s]
MAX_JOINTS = 31  # one actuator group a joint, and MuJoCo disables actuator groups 0..30

LINK_RADIUS = 0.012  # [m] capsule from a joint to the next one
BRACKET_MASS = 0.025  # [kg] frame and horn of one link, spread along its capsule
SERVO_BOX = np.array([0.0285, 0.0465, 0.034])  # [m] XM430 case; scaled by (mass / 0.082)^(1/3)
SERVO_BOX_MASS = 0.082  # [kg] the mass SERVO_BOX is the size of
# Links whose joints lie closer than this along the chain overlap by construction: no contacts.
CONTACT_FREE_REACH = 0.06  # [m]

ARM_RGBA = (0.85, 0.55, 0.15, 1.0)
SERVO_RGBA = (0.12, 0.12, 0.12, 1.0)
ARM_CONTYPE = 1


def link_name(joint_name: str) -> str:
    """The body that joint `joint_name` moves."""
    return f"{joint_name}_link"


def _scene_path() -> Path:
    """sim/scene.xml: installed as package data, or the source tree's sim/."""
    scene = data_dir("sim") / SCENE_FILE
    if not scene.is_file():
        raise HardwareError(f"the MuJoCo scene {SCENE_FILE} is missing from {scene.parent}; reinstall armctl")
    return scene


def _servo_box_size(mass: float) -> np.ndarray:
    """Half sizes [m] of a box standing for a servo of `mass` [kg]."""
    return SERVO_BOX / 2 * (mass / SERVO_BOX_MASS) ** (1 / 3)


def _arm_geom(body, *, name: str, rgba, mass: float):
    geom = body.add_geom()
    geom.name = name
    geom.rgba = rgba
    geom.mass = mass
    geom.contype = ARM_CONTYPE
    geom.conaffinity = ARM_CONTYPE
    return geom


def _add_link_geoms(body, name: str, to_next: np.ndarray, next_servo: ServoDynamics | None):
    """A capsule from the joint to the next joint (or tool) and the next joint's servo case."""
    length = float(np.linalg.norm(to_next))
    geom = _arm_geom(body, name=f"{name}_bracket", rgba=ARM_RGBA, mass=BRACKET_MASS)
    if length > 2 * LINK_RADIUS:
        geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        geom.fromto = np.concatenate([np.zeros(3), to_next])
        geom.size = [LINK_RADIUS, 0, 0]
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [LINK_RADIUS, 0, 0]
    if next_servo is not None:
        case = _arm_geom(body, name=f"{name}_servo", rgba=SERVO_RGBA, mass=next_servo.mass)
        case.type = mujoco.mjtGeom.mjGEOM_BOX
        case.size = _servo_box_size(next_servo.mass)
        case.pos = to_next


def _add_joint(body, joint, dynamics: ServoDynamics):
    hinge = body.add_joint()
    hinge.name = joint.name
    hinge.type = mujoco.mjtJoint.mjJNT_HINGE
    hinge.axis = joint.axis
    hinge.pos = np.zeros(3)
    hinge.range = joint.limits
    hinge.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    hinge.damping = [dynamics.damping, 0, 0]  # linear term only (MuJoCo 4: polynomial damping)
    hinge.armature = dynamics.armature
    hinge.frictionloss = dynamics.frictionloss


def _add_actuator(spec: mujoco.MjSpec, index: int, joint, dynamics: ServoDynamics):
    actuator = spec.add_actuator()
    actuator.name = joint.name
    actuator.target = joint.name
    actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
    actuator.set_to_position(kp=dynamics.kp)
    # No control range: a servo's position controller takes any setpoint, the joint's range is its
    # hard stop. Backend.command keeps the control loop's commands within the limits.
    actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    actuator.forcerange = [-dynamics.force_limit, dynamics.force_limit]
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.group = index  # its own group, so MujocoBackend can disable it alone


def _contact_free_pairs(arm: ArmSpec) -> list[tuple[int, int]]:
    """Link pairs (i, j), i < j, that never collide: adjacent, in the same joint group (one
    mechanical assembly, such as a 3-joint shoulder, built not to hit itself within its
    limits), or with joints closer than the reach."""
    reach = np.cumsum([0.0] + [float(np.linalg.norm(j.origin)) for j in arm.joints[1:]])
    n = len(arm.joints)
    return [(i, j) for i in range(n) for j in range(i + 1, n)
            if j == i + 1 or arm.joints[i].group == arm.joints[j].group
            or reach[j] - reach[i] < CONTACT_FREE_REACH]


def add_arm(spec: mujoco.MjSpec, arm: ArmSpec) -> None:
    """Add the arm's links, joints, sites and position actuators to `spec` at the world origin."""
    if len(arm.joints) > MAX_JOINTS:
        raise HardwareError(f"arm {arm.name}: {len(arm.joints)} joints, the simulation takes at most {MAX_JOINTS}")
    dynamics = [servo_dynamics(joint.servo.model) for joint in arm.joints]
    first = dynamics[0]
    base_case = _arm_geom(spec.worldbody, name="base_servo", rgba=SERVO_RGBA, mass=first.mass)
    base_case.type = mujoco.mjtGeom.mjGEOM_BOX
    base_case.size = _servo_box_size(first.mass)
    base_case.pos = arm.joints[0].origin
    base_case.contype = base_case.conaffinity = 0
    parent = spec.worldbody
    for index, joint in enumerate(arm.joints):
        body = parent.add_body()
        body.name = link_name(joint.name)
        body.pos = joint.origin
        _add_joint(body, joint, dynamics[index])
        site = body.add_site()
        site.name = joint.name
        last = index + 1 == len(arm.joints)
        to_next = arm.tool if last else arm.joints[index + 1].origin
        _add_link_geoms(body, joint.name, np.asarray(to_next, float), None if last else dynamics[index + 1])
        _add_actuator(spec, index, joint, dynamics[index])
        parent = body
    tool = parent.add_site()
    tool.name = TOOL_SITE
    tool.pos = arm.tool
    first_link = link_name(arm.joints[0].name)
    spec.add_exclude(bodyname1="world", bodyname2=first_link)
    for i, j in _contact_free_pairs(arm):
        spec.add_exclude(bodyname1=link_name(arm.joints[i].name), bodyname2=link_name(arm.joints[j].name))


def arm_spec(arm: ArmSpec, *, timestep: float | None = None, scene: bool = True) -> mujoco.MjSpec:
    """An MjSpec of the arm, standing in sim/scene.xml (`scene=True`) or alone; angles in radians."""
    spec = mujoco.MjSpec.from_file(str(_scene_path())) if scene else mujoco.MjSpec()
    spec.modelname = arm.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = DEFAULT_TIMESTEP if timestep is None else float(timestep)
    if not 0 < spec.option.timestep <= 0.01:
        raise HardwareError(f"simulation timestep {timestep!r} s: expected 0 < timestep <= 0.01")
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    add_arm(spec, arm)
    return spec


def build_model(arm: ArmSpec, *, timestep: float | None = None, scene: bool = True) -> mujoco.MjModel:
    """The compiled MjModel of `arm` (see `arm_spec`)."""
    spec = arm_spec(arm, timestep=timestep, scene=scene)
    try:
        return spec.compile()
    except ValueError as e:
        raise HardwareError(f"arm {arm.name}: MuJoCo cannot compile the generated model: {e}") from e


def joint_qpos_indices(model: mujoco.MjModel, arm: ArmSpec) -> np.ndarray:
    """(n,) int indices into qpos / qvel / ctrl of the arm's joints, in chain order."""
    return np.array([model.jnt_qposadr[model.joint(name).id] for name in arm.joint_names])


class FrameStates(NamedTuple):
    """World poses of named frames for a batch of joint configurations."""

    names: tuple[str, ...]  # (m,) link bodies in chain order, then TOOL_SITE
    positions: np.ndarray  # (N, m, 3) [m] in the world (= base) frame
    quats: np.ndarray  # (N, m, 4) (w, x, y, z), frame to world


def mujoco_fk(arm: ArmSpec, angles: np.ndarray) -> FrameStates:
    """MuJoCo's own forward kinematics (mj_kinematics) of every link and the tool site.

    angles: (N, n) or (n,) joint angles [rad] in chain order; a (n,) input gives N = 1.
    """
    angles = np.atleast_2d(np.asarray(angles, dtype=float))
    n = len(arm.joints)
    if angles.ndim != 2 or angles.shape[1] != n:
        raise ShapeError(f"angles: expected shape (N, {n}) for arm {arm.name}, got {np.shape(angles)}")
    model = build_model(arm, scene=False)
    data = mujoco.MjData(model)
    qpos_index = joint_qpos_indices(model, arm)
    body_ids = [model.body(link_name(name)).id for name in arm.joint_names]
    tool_id = model.site(TOOL_SITE).id
    positions = np.empty((len(angles), n + 1, 3))
    quats = np.empty((len(angles), n + 1, 4))
    for k, q in enumerate(angles):
        data.qpos[qpos_index] = q
        mujoco.mj_kinematics(model, data)
        positions[k, :n] = data.xpos[body_ids]
        quats[k, :n] = data.xquat[body_ids]
        positions[k, n] = data.site_xpos[tool_id]
        mujoco.mju_mat2Quat(quats[k, n], data.site_xmat[tool_id])
    names = tuple(link_name(name) for name in arm.joint_names) + (TOOL_SITE,)
    return FrameStates(names, positions, quats)
