"""MP4 videos of a motion, rendered after it from the recorded (or planned) joint angles.

Never inside the control loop: a run keeps its measured angles in a `StateRecorder` sink (one
copy of n floats a cycle), and `render_video` draws them afterwards with MuJoCo's offscreen
renderer, framed by `scene.rendering.framing_camera` (the whole arm, any arm file), at `fps`
frames a second of the motion's own clock, encoded as H.264 by PyAV (FFmpeg's libraries).
Needs OpenGL offscreen: MUJOCO_GL=egl (or osmesa) before MuJoCo is imported.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import mujoco
import numpy as np

from armctl.control.runlog import Cycle, RunStart, RunSummary
from armctl.scene.collisions import checking_model
from armctl.scene.model import joint_qpos_indices
from armctl.scene.rendering import framing_camera, offscreen_renderer

DEFAULT_FPS = 30.0
DEFAULT_SIZE = (640, 480)  # (width, height) [px]; even, as H.264's 4:2:0 chroma needs
CODEC = "libx264"


class StateRecorder:
    """A run sink that keeps the run clock [s] and the measured angles [rad] of every cycle, for
    `render_video` once the run is over; `path`: the video it is for."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.cycles = 0
        self.clock: list[float] = []
        self.angles: list[np.ndarray] = []

    def open(self, start: RunStart) -> None:
        self.start = start

    def write(self, cycle: Cycle) -> None:
        self.clock.append(cycle.clock)
        self.angles.append(cycle.reading.position)
        self.cycles += 1

    def close(self, summary: RunSummary) -> None:
        pass


def frame_times(duration: float, fps: float) -> np.ndarray:
    """(F,) [s] 0, 1/fps, ... up to `duration`: floor(duration * fps) + 1 frames."""
    return np.arange(math.floor(duration * fps + 1e-9) + 1) / fps


def resample(times: np.ndarray, angles: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(F, n) angles [rad] at `at` (F,) [s], linear between the samples (times (N,), angles (N, n))."""
    return np.column_stack([np.interp(at, times, angles[:, j]) for j in range(angles.shape[1])])


def render_video(arm, times, angles, path: str | Path, *, obstacles=(), fps: float = DEFAULT_FPS,
                 size: tuple[int, int] = DEFAULT_SIZE) -> int:
    """Write `path` (.mp4): the arm `arm` (ArmSpec) at `angles` (N, n) [rad] over `times` (N,) [s]
    from times[0], with `obstacles`; returns the number of frames. SetupError when OpenGL cannot
    start; OSError when the file cannot be written."""
    import av

    times = np.asarray(times, dtype=float)
    angles = np.atleast_2d(np.asarray(angles, dtype=float))
    at = times[0] + frame_times(times[-1] - times[0], fps)
    frames = resample(times, angles, at)
    model = checking_model(arm, obstacles)
    data = mujoco.MjData(model)
    qpos = joint_qpos_indices(model, arm)
    width, height = size
    renderer = offscreen_renderer(model, width, height)
    camera = framing_camera(model, arm)
    try:
        with av.open(str(path), mode="w", format="mp4") as container:
            stream = container.add_stream(CODEC, rate=Fraction(fps).limit_denominator(1001))
            stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
            for q in frames:
                data.qpos[qpos] = q
                mujoco.mj_kinematics(model, data)
                renderer.update_scene(data, camera=camera)
                picture = av.VideoFrame.from_ndarray(renderer.render(), format="rgb24")
                for packet in stream.encode(picture):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
    finally:
        renderer.close()
    return len(frames)
