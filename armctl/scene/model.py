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
from armctl.errors import HardwareError, InputError, ShapeError
from armctl.scene.actuators import ServoDynamics, servo_dynamics
from armctl.resources import data_dir

TOOL_SITE = "tool"
SCENE_FILE = "scene.xml"
DEFAULT_TIMESTEP = 0.002  # [s]
MAX_JOINTS = 31  # one actuator group a joint, and MuJoCo disables actuator groups 0..30

BRACKET_MASS = 0.025  # [kg] frame and horn of one link, spread along its capsule
# Servo cases (W, H, D) [m], D along the output shaft (the joint axis), H along the case's
# long side, by model series: the e-manual's dimension drawings (XL330 20 x 34 x 26 mm; XL430,
# XC430, XM430, XH430 28.5 x 46.5 x 34 mm; XM540 33.5 x 58.5 x 44 mm).
SERVO_CASES = {"XL330": (0.020, 0.034, 0.026), "XL430": (0.0285, 0.0465, 0.034),
               "XC430": (0.0285, 0.0465, 0.034), "XM430": (0.0285, 0.0465, 0.034),
               "XH430": (0.0285, 0.0465, 0.034), "XM540": (0.0335, 0.0585, 0.044)}
# A model of another series: the XM430 case scaled by (mass / 0.082 kg)^(1/3).
DEFAULT_CASE, DEFAULT_CASE_MASS = SERVO_CASES["XM430"], 0.082
# The output shaft sits this fraction of H from the case's end; the case reaches back along
# the link that carries it (X-series horns sit near one end of the long side).
HORN_FROM_END = 0.25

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


def servo_case(model: str, mass: float) -> np.ndarray:
    """(W, H, D) [m] of the case of servo `model` (e.g. "XM430-W350") of `mass` [kg]."""
    series = model.partition("-")[0]
    if series in SERVO_CASES:
        return np.array(SERVO_CASES[series])
    return np.array(DEFAULT_CASE) * (mass / DEFAULT_CASE_MASS) ** (1 / 3)


class CasePose(NamedTuple):
    """Where a servo case sits in the link that carries it."""

    half_size: np.ndarray  # (3,) [m] along the case's W, H, D
    pos: np.ndarray  # (3,) [m] centre, in the carrying link's frame
    quat: np.ndarray  # (4,) w x y z, case axes (W, H, D) to the link frame


def case_pose(size: np.ndarray, joint_pos: np.ndarray, axis: np.ndarray, incoming: np.ndarray) -> CasePose:
    """The case of the servo driving a joint at `joint_pos` about `axis`, reached along `incoming`
    (the link from the previous joint) [m, link frame]: D along the axis; H along the incoming
    link (its part across the axis), the shaft HORN_FROM_END of H from the case's far end; a
    joint whose incoming link runs along its axis (a roll) has its case behind the shaft."""
    axis = axis / np.linalg.norm(axis)
    across = incoming - np.dot(incoming, axis) * axis
    if np.linalg.norm(across) > 1e-9 * max(1.0, float(np.linalg.norm(incoming))):
        height = across / np.linalg.norm(across)
        pos = joint_pos - height * size[1] * (0.5 - HORN_FROM_END)
    else:
        helper = np.array([0.0, 1.0, 0.0]) if abs(axis[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        height = np.cross(axis, helper)
        height /= np.linalg.norm(height)
        behind = np.sign(np.dot(incoming, axis)) or 1.0
        pos = joint_pos - behind * axis * size[2] / 2
    width = np.cross(height, axis)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([width, height, axis]).ravel())
    return CasePose(np.asarray(size) / 2, pos, quat)


def _arm_geom(body, *, name: str, rgba, mass: float):
    geom = body.add_geom()
    geom.name = name
    geom.rgba = rgba
    geom.mass = mass
    geom.contype = ARM_CONTYPE
    geom.conaffinity = ARM_CONTYPE
    return geom


def _add_case(body, name: str, pose: CasePose, mass: float):
    case = _arm_geom(body, name=name, rgba=SERVO_RGBA, mass=mass)
    case.type = mujoco.mjtGeom.mjGEOM_BOX
    case.size = pose.half_size
    case.pos = pose.pos
    case.quat = pose.quat
    return case


def _add_link_geoms(body, name: str, to_next: np.ndarray, radius: float):
    """The link's capsule of `radius` [m] from its joint to the next joint (or the tool)."""
    geom = _arm_geom(body, name=f"{name}_bracket", rgba=ARM_RGBA, mass=BRACKET_MASS)
    geom.size = [radius, 0, 0]
    if float(np.linalg.norm(to_next)) > 2 * radius:
        geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        geom.fromto = np.concatenate([np.zeros(3), to_next])
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE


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


def collocated_pairs(arm: ArmSpec) -> list[tuple[int, int]]:
    """Link pairs (i, j), j > i + 1, that touch in every pose: link i carries the case of joint
    i + 1, and joints i + 1 .. j form one joint group packed closer along the chain than that
    case is long (one compact assembly, like armctl-4's shoulder or armctl-6's wrist, whose
    case sits within millimetres of link j whatever the angles; the group's limits keep it from
    hitting itself). Neighbours across a joint (j = i + 1) are MuJoCo's parent and child, which
    never collide."""
    pairs = []
    for i in range(len(arm.joints)):
        for j in range(i + 2, len(arm.joints)):
            assembly = arm.joints[i + 1:j + 1]
            if {joint.group for joint in assembly} != {assembly[0].group}:
                break
            spread = sum(float(np.linalg.norm(joint.origin)) for joint in assembly[1:])
            model = assembly[0].servo.model
            if spread < servo_case(model, servo_dynamics(model).mass)[1]:
                pairs.append((i, j))
    return pairs


def add_arm(spec: mujoco.MjSpec, arm: ArmSpec) -> None:
    """Add the arm's links, servo cases, joints, sites and position actuators to `spec` at the
    world origin. The base servo's case stands in the world body; every other servo's case is
    carried by the link before its joint."""
    if len(arm.joints) > MAX_JOINTS:
        raise HardwareError(f"arm {arm.name}: {len(arm.joints)} joints, the simulation takes at most {MAX_JOINTS}")
    dynamics = [servo_dynamics(joint.servo.model) for joint in arm.joints]
    parent, incoming = spec.worldbody, np.asarray(arm.joints[0].origin, float)
    _add_case(parent, "base_servo", case_pose(servo_case(arm.joints[0].servo.model, dynamics[0].mass),
                                              incoming, np.asarray(arm.joints[0].axis), incoming), dynamics[0].mass)
    for index, joint in enumerate(arm.joints):
        body = parent.add_body()
        body.name = link_name(joint.name)
        body.pos = joint.origin
        _add_joint(body, joint, dynamics[index])
        site = body.add_site()
        site.name = joint.name
        last = index + 1 == len(arm.joints)
        to_next = np.asarray(arm.tool if last else arm.joints[index + 1].origin, float)
        _add_link_geoms(body, joint.name, to_next, arm.link_radius)
        if not last:
            nxt = arm.joints[index + 1]
            size = servo_case(nxt.servo.model, dynamics[index + 1].mass)
            _add_case(body, f"{joint.name}_servo", case_pose(size, to_next, np.asarray(nxt.axis), to_next),
                      dynamics[index + 1].mass)
        _add_actuator(spec, index, joint, dynamics[index])
        parent = body
    tool = parent.add_site()
    tool.name = TOOL_SITE
    tool.pos = arm.tool
    first_link = link_name(arm.joints[0].name)
    spec.add_exclude(bodyname1="world", bodyname2=first_link)  # the first link turns on the base
    for i, j in collocated_pairs(arm):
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
    return compile_spec(arm, arm_spec(arm, timestep=timestep, scene=scene))


def compile_spec(arm: ArmSpec, spec: mujoco.MjSpec) -> mujoco.MjModel:
    """`spec.compile()`; MuJoCo's refusal as bad input naming the arm file (nothing has moved)."""
    try:
        return spec.compile()
    except ValueError as e:
        reason = " ".join(str(e).replace("Error:", "").split())
        raise InputError(f"{arm.source or 'arm ' + arm.name}: MuJoCo cannot compile the model generated from "
                         f"this arm: {reason}") from e


def joint_qpos_indices(model: mujoco.MjModel, arm: ArmSpec) -> np.ndarray:
    """(n,) int indices into qpos / qvel / ctrl of the arm's joints, in chain order."""
    return np.array([model.jnt_qposadr[model.joint(name).id] for name in arm.joint_names])


class FrameStates(NamedTuple):
    """World poses of named frames for a batch of joint configurations."""

    names: tuple[str, ...]  # (m,) link bodies in chain order, then TOOL_SITE
    positions: np.ndarray  # (N, m, 3) [m] in the world (= base) frame
    quats: np.ndarray  # (N, m, 4) (w, x, y, z), frame to world


class FramePoser:
    """MuJoCo's own forward kinematics (mj_kinematics) of every link and the tool site of `arm`
    in `model` (the arm's model, alone or in a scene, with obstacles or not), reused call to call."""

    def __init__(self, model: mujoco.MjModel, arm: ArmSpec):
        self.arm = arm
        self.model = model
        self.data = mujoco.MjData(model)
        self._qpos = joint_qpos_indices(model, arm)
        self.body_ids = np.array([model.body(link_name(name)).id for name in arm.joint_names])
        self._tool = model.site(TOOL_SITE).id
        self.names = tuple(link_name(name) for name in arm.joint_names) + (TOOL_SITE,)

    def __call__(self, angles: np.ndarray) -> FrameStates:
        """angles: (N, n) or (n,) joint angles [rad] in chain order; a (n,) input gives N = 1."""
        angles = np.atleast_2d(np.asarray(angles, dtype=float))
        n = len(self.arm.joints)
        if angles.ndim != 2 or angles.shape[1] != n:
            raise ShapeError(f"angles: expected shape (N, {n}) for arm {self.arm.name}, got {np.shape(angles)}")
        model, data = self.model, self.data
        positions = np.empty((len(angles), n + 1, 3))
        quats = np.empty((len(angles), n + 1, 4))
        for k, q in enumerate(angles):
            data.qpos[self._qpos] = q
            mujoco.mj_kinematics(model, data)
            positions[k, :n] = data.xpos[self.body_ids]
            quats[k, :n] = data.xquat[self.body_ids]
            positions[k, n] = data.site_xpos[self._tool]
            mujoco.mju_mat2Quat(quats[k, n], data.site_xmat[self._tool])
        return FrameStates(self.names, positions, quats)


def mujoco_fk(arm: ArmSpec, angles: np.ndarray) -> FrameStates:
    """MuJoCo's own forward kinematics (mj_kinematics) of every link and the tool site.

    angles: (N, n) or (n,) joint angles [rad] in chain order; a (n,) input gives N = 1.
    """
    return FramePoser(build_model(arm, scene=False), arm)(angles)
