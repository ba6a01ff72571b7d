"""`MujocoBackend`: the arm's servos simulated in MuJoCo, behind the `Backend` protocol.

The clock is simulation time: `wait_until(t)` steps the physics (lockstep, as fast as the
machine goes, or paced to the monotonic clock with ``realtime=True``). Like real servos the
joints start limp after `connect()`; `enable()` holds the present position.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from armctl.config.arm import ArmSpec
from armctl.errors import HardwareError, InputError
from armctl.hardware.backend import BackendBase, JointState
from armctl.scene.model import build_model, joint_qpos_indices
from armctl.scene.rendering import display_available, framing_camera, offscreen_renderer, write_png

logger = logging.getLogger(__name__)

_STEP_TOLERANCE = 1e-6  # [timesteps] a clock this close below a target counts as there
VIEWER_CLOSE_TIMEOUT = 5.0  # [s]
REALTIME_SLACK = 0.1  # [s] realtime pacing that falls further behind the wall clock starts afresh


class MujocoBackend(BackendBase):
    """The arm `arm` simulated in MuJoCo: its joints are position-controlled servos.

    realtime: pace `wait_until` to the monotonic clock; viewer: show the passive MuJoCo viewer
    (needs a display); timestep: physics step [s], default `mujoco_model.DEFAULT_TIMESTEP`.
    """

    def __init__(self, arm: ArmSpec, *, realtime: bool = False, viewer: bool = False,
                 timestep: float | None = None):
        super().__init__(arm)
        self.realtime = realtime
        self.viewer = viewer
        self.timestep = timestep
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None
        self._viewer = None
        self._viewer_threads: list[threading.Thread] = []
        self._pace: tuple[float, float] | None = None  # (sim time, monotonic time) at pacing start
        self._nominal_forcerange: np.ndarray | None = None
        self._nominal_range: np.ndarray | None = None

    # -- lifecycle ---------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self._model is not None

    @property
    def label(self) -> str:
        return f"simulation of {self.arm.name}"

    def _connect(self) -> None:
        """Build the model and data; the joints start at zero angles with torque off."""
        if self.viewer and not display_available():
            raise HardwareError("the MuJoCo viewer needs a display and neither $DISPLAY nor $WAYLAND_DISPLAY "
                                "is set; run without the viewer (or set a display)")
        model = build_model(self.arm, timestep=self.timestep)
        data = mujoco.MjData(model)
        self._qpos = joint_qpos_indices(model, self.arm)
        self._dof = np.array([model.jnt_dofadr[model.joint(name).id] for name in self.joint_names])
        self._actuator = np.array([model.actuator(name).id for name in self.joint_names])
        self._joint_id = np.array([model.joint(name).id for name in self.joint_names])
        self._nominal_forcerange = model.actuator_forcerange.copy()
        self._nominal_range = model.jnt_range.copy()
        model.opt.disableactuator = self._group_bits(model, range(len(self.joint_names)))
        mujoco.mj_forward(model, data)
        self._model, self._data = model, data
        if self.viewer:
            from mujoco import viewer  # only with a display: the viewer kills the process without one

            before = set(threading.enumerate())
            self._viewer = viewer.launch_passive(model, data)
            # Its render thread must end before the process does, or GLFW dies mid-frame (X error).
            self._viewer_threads = [t for t in threading.enumerate() if t not in before]
        logger.info("simulating %s: %d joints, timestep %g s", self.arm.name, len(self.joint_names),
                    model.opt.timestep)

    def _close(self) -> None:
        """Torque off and release the simulation."""
        self._disable(range(len(self.joint_names)))
        if self._viewer is not None:
            self._viewer.close()
            for thread in self._viewer_threads:
                thread.join(timeout=VIEWER_CLOSE_TIMEOUT)
            self._viewer = None
        self._model = self._data = None

    # -- torque ------------------------------------------------------------------------

    def _group_bits(self, model: mujoco.MjModel, indices) -> int:
        """The `opt.disableactuator` bits of the joints `indices` (one actuator group each)."""
        return sum(1 << int(model.actuator_group[self._actuator[i]]) for i in indices)

    def _enable(self, indices: list[int]) -> None:
        model, data = self._physics()
        for i in indices:
            data.ctrl[self._actuator[i]] = data.qpos[self._qpos[i]]
        model.opt.disableactuator &= ~self._group_bits(model, indices)
        mujoco.mj_forward(model, data)

    def _disable(self, indices) -> None:
        """Torque off: the actuators exert exactly 0."""
        model, data = self._physics()
        model.opt.disableactuator |= self._group_bits(model, indices)
        mujoco.mj_forward(model, data)

    def enabled(self) -> np.ndarray:
        """(n,) bool: which joints have torque on."""
        model, _ = self._physics()
        return np.array([not model.opt.disableactuator >> int(model.actuator_group[a]) & 1
                         for a in self._actuator])

    # -- state -------------------------------------------------------------------------

    def _physics(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        self.require_connected()
        return self._model, self._data

    @property
    def model(self) -> mujoco.MjModel:
        """The live MjModel (for tests, the emulator and fault injection)."""
        return self._physics()[0]

    @property
    def data(self) -> mujoco.MjData:
        """The live MjData."""
        return self._physics()[1]

    def _read(self) -> JointState:
        """Positions [rad], velocities [rad/s] and motor torques [N m] at simulation time.

        The motor's torque is what a servo's current measures: the actuator's force less the
        back-EMF, which the model carries as joint damping (`scene.actuators`). A free joint near
        its no-load speed reads little; a blocked one reads its stall torque; torque off reads 0.
        """
        data = self._data
        motor = data.actuator_force[self._actuator] + data.qfrc_damper[self._dof]
        return JointState(time=float(data.time), position=data.qpos[self._qpos].copy(),
                          velocity=data.qvel[self._dof].copy(), effort=np.where(self.enabled(), motor, 0.0))

    def _command(self, positions: np.ndarray) -> None:
        self._data.ctrl[self._actuator] = positions

    def drive(self, setpoints) -> None:
        """The servos' own position setpoints (n,) [rad], not bounded by the joint limits.

        The emulated servo firmware's path (the control loop's is `command`, which keeps to the
        limits): a setpoint past a joint's range drives it into its hard stop, the range.
        """
        self._physics()
        self._data.ctrl[self._actuator] = setpoints

    def set_positions(self, positions: np.ndarray) -> None:
        """Place the arm at `positions` (n,) [rad] at rest; enabled joints hold there."""
        angles = self.checked_positions(positions, "set_positions")
        model, data = self._physics()
        data.qpos[self._qpos] = angles
        data.qvel[self._dof] = 0.0
        data.ctrl[self._actuator] = angles
        mujoco.mj_forward(model, data)

    # -- clock -------------------------------------------------------------------------

    def now(self) -> float:
        """Simulation time [s]."""
        return float(self._physics()[1].time)

    def _wait_until(self, t: float) -> None:
        """Step the physics until simulation time >= `t` [s] (and, with realtime, the wall clock too)."""
        model, data = self._model, self._data
        dt = model.opt.timestep
        steps = math.ceil((t - data.time) / dt - _STEP_TOLERANCE)
        if steps <= 0:
            return
        warnings_before = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        if self.realtime or self._viewer is not None:
            self._paced_steps(model, data, steps)
        else:
            mujoco.mj_step(model, data, steps)
        mujoco.mj_forward(model, data)  # forces, bias and sensors of the state reached, for read()
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number != warnings_before:
            raise HardwareError(f"simulation of {self.arm.name} became unstable near t = {data.time:.3f} s "
                                "(bad accelerations); try a smaller timestep")

    def resume_pacing(self) -> None:
        """With realtime: pace from now on, after the caller left the physics still on purpose (a
        served arm while it plans), instead of warning that the simulation fell behind."""
        self._pace = None

    def _paced_steps(self, model, data, steps: int) -> None:
        if self._pace is None:
            self._pace = (float(data.time), time.monotonic())
        chunk = max(1, round(1 / 60 / model.opt.timestep))  # about one viewer frame
        while steps > 0:
            n = min(chunk, steps)
            mujoco.mj_step(model, data, n)
            steps -= n
            if self._viewer is not None:
                self._viewer.sync()
            if self.realtime:
                sim0, wall0 = self._pace
                ahead = (data.time - sim0) - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -REALTIME_SLACK:  # the caller paused or the machine is too slow
                    logger.warning("simulation %.3f s behind real time; pacing from now on", -ahead)
                    self._pace = (float(data.time), time.monotonic())

    # -- faults ------------------------------------------------------------------------

    def set_force_limit(self, joint: str, torque: float) -> None:
        """Emulate a weak servo: joint `joint` exerts at most `torque` [N m] (>= 0)."""
        if not (math.isfinite(torque) and torque >= 0):
            raise InputError(f"force limit of {joint}: expected a torque >= 0 N m, got {torque!r}")
        i, = self.joint_indices(joint)
        model, _ = self._physics()
        model.actuator_forcerange[self._actuator[i]] = (-torque, torque)

    def block_joint(self, joint: str, lower: float, upper: float) -> None:
        """Emulate an obstacle: joint `joint` meets a hard stop outside [lower, upper] [rad]."""
        if not lower < upper:
            raise InputError(f"block of {joint}: expected lower < upper, got [{lower!r}, {upper!r}]")
        i, = self.joint_indices(joint)
        model, _ = self._physics()
        model.jnt_range[self._joint_id[i]] = (lower, upper)

    def clear_faults(self) -> None:
        """Undo `set_force_limit` and `block_joint`."""
        model, _ = self._physics()
        model.actuator_forcerange[:] = self._nominal_forcerange
        model.jnt_range[:] = self._nominal_range

    # -- pictures ----------------------------------------------------------------------

    def render_png(self, path: str | Path, width: int = 640, height: int = 480) -> Path:
        """Render the scene offscreen, framed by `scene.rendering.framing_camera`, into the PNG file `path`.

        Needs an OpenGL context: MUJOCO_GL=egl or osmesa set before Python starts, or a display.
        """
        model, data = self._physics()
        renderer = offscreen_renderer(model, width, height)
        try:
            renderer.update_scene(data, camera=framing_camera(model, self.arm))
            pixels = renderer.render()
        finally:
            renderer.close()
        path = Path(path)
        write_png(path, pixels)
        return path
