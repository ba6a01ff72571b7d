"""The Rerun recording of a run or a plan: scalars per joint, the arm in 3-D, the tool's path.

Entities: ``joints/<joint>/command``, ``/measured``, ``/error`` [rad] (command − measured), one
row a cycle on the timelines ``time`` (the run's clock [s]) and ``cycle``; ``arm/<link>`` the
pose of every link body (MuJoCo's kinematics of the measured angles on the model generated from
the arm file, obstacles included: the geometry the simulation and the collision check use), its
capsules and servo boxes beneath it (``arm/<link>/<geom>``); ``arm/tool`` the tool point every
cycle and ``arm/tool_path`` its whole path at the end; ``plan/tool_path`` the planned path and
``plan/waypoints`` the waypoints as labelled points; ``events`` how the run ended (a fault as an
error). A plan alone (`record_plan`) logs ``joints/<joint>/planned`` and moves the arm along it.
Rerun's quaternions are (x, y, z, w): converted from armctl's (w, x, y, z) in `_xyzw` only.
"""

from __future__ import annotations

import re
import threading
import time
import uuid
from pathlib import Path

import mujoco
import numpy as np

from armctl.control.runlog import Cycle, RunStart, RunSummary
from armctl.scene.collisions import checking_model
from armctl.scene.model import TOOL_SITE, FramePoser

APPLICATION = "armctl"
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"  # what a viewer started with `rerun` listens on
SEND_PERIOD = 0.25  # [s] of wall time between two sends of the cycles gathered (as columns: one call per
# entity costs ~0.5 ms whatever its rows, so a call per cycle would cost the loop ~10 ms a cycle)
PLAN_RATE = 50.0  # [Hz] samples of a plan shown alone
PATH_COLOR, PLAN_COLOR = (255, 160, 40), (80, 160, 255)
FLUSH_TIMEOUT = 10.0  # [s] for the last data to reach the file or the viewer


class ViewerUnreachable(RuntimeError):
    """The recording could not be delivered (no viewer at the URL, a file that cannot be written)."""


def _deliver(stream) -> None:
    """Flush `stream` (ViewerUnreachable when its data cannot get through) and close its sinks."""
    try:
        stream.flush(timeout_sec=FLUSH_TIMEOUT)
    except RuntimeError as e:  # rerun raises RuntimeError("gRPC has been unable to connect for 6s, ...")
        raise ViewerUnreachable(str(e)) from e
    finally:
        stream.disconnect()


def _xyzw(quaternions: np.ndarray) -> np.ndarray:
    """(..., 4) (w, x, y, z) -> Rerun's (x, y, z, w)."""
    return np.roll(np.asarray(quaternions, dtype=float), -1, axis=-1)


def _let_the_loop_run() -> None:
    """Release the interpreter lock between two sends (~0.5 ms each): the control loop's thread,
    woken from its wait, then gets it at once instead of after the 5 ms switch interval."""
    time.sleep(0)


def _entity(name: str) -> str:
    """A MuJoCo name as one entity-path part (letters, digits, '_', '-')."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)


def open_stream(*, save: str | Path | None = None, spawn: bool = False, connect: str | None = None):
    """A Rerun RecordingStream sending to a file, a viewer it spawns and/or a viewer at a gRPC URL."""
    import rerun as rr

    stream = rr.RecordingStream(APPLICATION, recording_id=uuid.uuid4())
    sinks = []
    if save is not None:
        sinks.append(rr.FileSink(str(save)))
    if spawn:
        rr.spawn(connect=False)
        sinks.append(rr.GrpcSink(DEFAULT_URL))
    if connect is not None:
        sinks.append(rr.GrpcSink(connect))
    stream.set_sinks(*sinks)
    return stream


class ArmScene:
    """The arm's model (with `obstacles`) as Rerun entities; places the links for given angles."""

    def __init__(self, arm, obstacles=()):
        self.arm = arm
        self.model = checking_model(arm, obstacles)
        self.poser = FramePoser(self.model, arm)
        self.links = [_entity(name) for name in self.poser.names[:-1]]

    def log_geometry(self, stream) -> None:
        """Every geom but the floor, static, under its body's entity (the link bodies are posed later)."""
        import rerun as rr

        model = self.model
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        arm_bodies = set(self.poser.body_ids.tolist())
        for body in range(model.nbody):
            if body not in arm_bodies:  # world, obstacles: where they stand, for good
                stream.log(self._body_path(body), rr.Transform3D(translation=data.xpos[body],
                                                                  quaternion=_xyzw(data.xquat[body])), static=True)
        for g in range(model.ngeom):
            kind, size = model.geom_type[g], model.geom_size[g]
            pos, quat = model.geom_pos[g], model.geom_quat[g]
            color = (np.asarray(model.geom_rgba[g]) * 255).astype(np.uint8)
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis = np.zeros(3)
                mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), quat)
                shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[pos - axis * size[1]],
                                      quaternions=[_xyzw(quat)], colors=[color])
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                shape = rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[_xyzw(quat)], colors=[color],
                                   fill_mode="solid")
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[color],
                                        fill_mode="solid")
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                                       quaternions=[_xyzw(quat)], colors=[color])
            else:  # the floor plane: the viewer has its own grid
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            stream.log(f"{self._body_path(model.geom_bodyid[g])}/{_entity(name)}", shape, static=True)

    def _body_path(self, body: int) -> str:
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
        return f"arm/{_entity(name)}"

    def tool_points(self, angles: np.ndarray) -> np.ndarray:
        """(N, 3) [m] tool positions at `angles` (N, n) [rad]."""
        return self.poser(angles).positions[:, -1]

    def send_poses(self, stream, indexes, angles: np.ndarray) -> np.ndarray:
        """Pose every link at `angles` (N, n) [rad] on `indexes` (Rerun time columns); the tool points (N, 3)."""
        import rerun as rr

        frames = self.poser(angles)
        for i, link in enumerate(self.links):
            stream.send_columns(f"arm/{link}", indexes=indexes, columns=rr.Transform3D.columns(
                translation=frames.positions[:, i], quaternion=_xyzw(frames.quats[:, i])))
            _let_the_loop_run()
        tool = frames.positions[:, -1]
        stream.send_columns(f"arm/{TOOL_SITE}", indexes=indexes,
                            columns=rr.Points3D.columns(positions=tool).partition([1] * len(tool)))
        return tool

    def log_plan(self, stream, angles: np.ndarray, keyframes=()) -> None:
        """The planned tool path through `angles` (N, n) [rad] and the waypoints (`Keyframe`s), static."""
        import rerun as rr

        stream.log("plan/tool_path", rr.LineStrips3D([self.tool_points(angles)], colors=[PLAN_COLOR]), static=True)
        keyframes = list(keyframes)
        if keyframes:
            points = self.tool_points(np.array([k.angles for k in keyframes]))
            stream.log("plan/waypoints", rr.Points3D(points, labels=[k.name for k in keyframes], radii=[0.006],
                                                     colors=[PLAN_COLOR], show_labels=True), static=True)


def _send_scalars(stream, names, indexes, **series: np.ndarray) -> None:
    """joints/<joint>/<series name> columns from (N, n) arrays [rad]."""
    import rerun as rr

    for i, name in enumerate(names):
        for label, values in series.items():
            stream.send_columns(f"joints/{_entity(name)}/{label}", indexes=indexes,
                                columns=rr.Scalars.columns(scalars=values[:, i]))
            _let_the_loop_run()


def _indexes(clock: np.ndarray, cycles: np.ndarray):
    import rerun as rr

    return [rr.TimeColumn("time", duration=clock), rr.TimeColumn("cycle", sequence=cycles)]


class RerunRecording:
    """A run sent to Rerun (a `control.runlog.RunSink`): to `save` (.rrd), a viewer it spawns
    (`spawn`) and/or the viewer at `connect` (gRPC URL). `arm`: the ArmSpec; `obstacles`: the
    declared obstacles (config.obstacles.Obstacle) of the arm and waypoint files.

    `write` only appends the cycle to a list; a thread of its own sends what has gathered every
    SEND_PERIOD (kinematics and Rerun's encoding, ~15 ms for a quarter second of cycles, off the
    control loop's thread), and `close` sends the rest."""

    def __init__(self, arm, obstacles=(), *, save: str | Path | None = None, spawn: bool = False,
                 connect: str | None = None):
        self.arm, self.obstacles = arm, tuple(obstacles)
        self.save, self.spawn, self.connect = save, spawn, connect
        self.path = Path(save) if save is not None else None  # the .rrd file, if any
        self.where = str(save) if save is not None else connect or "the Rerun viewer"
        self.cycles = 0
        self.stream = None
        self.error = ""  # why the recording did not get through, when it did not

    def open(self, start: RunStart) -> None:
        self.scene = ArmScene(self.arm, self.obstacles)
        self.stream = open_stream(save=self.save, spawn=self.spawn, connect=self.connect)
        self.scene.log_geometry(self.stream)
        self.scene.log_plan(self.stream, start.targets, getattr(start.trajectory, "keyframes", ()))
        self.names = start.joint_names
        self._buffer: list[Cycle] = []
        self._tool: list[np.ndarray] = []
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._sender = threading.Thread(target=self._send_periodically, name="armctl-rerun", daemon=True)
        self._sender.start()

    def write(self, cycle: Cycle) -> None:
        with self._lock:
            self._buffer.append(cycle)
        self.cycles += 1

    def _send_periodically(self) -> None:
        while not self._closing.wait(SEND_PERIOD):
            self._flush()

    def _flush(self) -> None:
        with self._lock:
            cycles, self._buffer = self._buffer, []
        if not cycles:
            return
        command = np.array([c.command for c in cycles])
        measured = np.array([c.reading.position for c in cycles])
        indexes = _indexes(np.array([c.clock for c in cycles]), np.array([c.index for c in cycles]))
        _send_scalars(self.stream, self.names, indexes, command=command, measured=measured, error=command - measured)
        self._tool.append(self.scene.send_poses(self.stream, indexes, measured))

    def close(self, summary: RunSummary) -> None:
        if self.stream is None:
            return
        import rerun as rr

        try:
            self._closing.set()
            self._sender.join()
            self._flush()
            stream = self.stream
            stream.set_time("time", duration=summary.duration)
            stream.set_time("cycle", sequence=max(summary.cycles - 1, 0))
            if self._tool:
                stream.log("arm/tool_path", rr.LineStrips3D([np.concatenate(self._tool)], colors=[PATH_COLOR]))
            level = "INFO" if summary.stopped == "completed" else "ERROR"
            stream.log("events", rr.TextLog(summary.render(), level=level))
            _deliver(stream)
        except ViewerUnreachable as e:  # the run is over and stopped safely: say it, do not raise from the stop
            self.error = str(e)
        finally:
            self.stream = None


def record_plan(plan, arm, obstacles=(), *, save: str | Path | None = None, spawn: bool = False,
                connect: str | None = None, rate: float = PLAN_RATE) -> int:
    """Send a planning Plan to Rerun: the arm moved along it at `rate` [Hz], the planned angles,
    the tool path and the waypoints. Returns the number of samples."""
    scene = ArmScene(arm, obstacles)
    stream = open_stream(save=save, spawn=spawn, connect=connect)
    try:
        scene.log_geometry(stream)
        steps = max(1, int(np.ceil(plan.duration * rate - 1e-9)))
        times = np.linspace(0.0, plan.duration, steps + 1)
        angles = plan.joint_angles(times)
        scene.log_plan(stream, angles, plan.keyframes)
        indexes = _indexes(times, np.arange(len(times)))
        _send_scalars(stream, arm.joint_names, indexes, planned=angles)
        scene.send_poses(stream, indexes, angles)
    finally:
        _deliver(stream)
    return len(times)
