"""Offscreen pictures of the scene: the OpenGL check, the camera that frames an arm, PNG files.

The camera is placed from the arm file alone, so it frames any arm in every pose it can
take: the sphere of the arm's reach about its first joint, cut at the floor (z = 0), must fit
the vertical field of view, seen from the scene's default azimuth and elevation (sim/scene.xml).
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from pathlib import Path

import mujoco
import numpy as np

from armctl.config.arm import ArmSpec
from armctl.errors import SetupError

_OFFSCREEN_GL = ("egl", "osmesa")
FRAME_MARGIN = 1.05 # the reach sphere's radius times this must fit the field of view


def display_available() -> bool:
    """True when a window can be opened: $DISPLAY or $WAYLAND_DISPLAY is set."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def offscreen_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen `mujoco.Renderer` of `model`; SetupError (with the fix) when OpenGL cannot start."""
    backend = os.environ.get("MUJOCO_GL", "").lower()
    if backend not in _OFFSCREEN_GL and not display_available():
        raise SetupError("offscreen rendering needs OpenGL: set MUJOCO_GL=egl (or osmesa) before "
                         f"starting Python, or a display; MUJOCO_GL is {backend or 'unset'!r}")
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # mujoco raises plain Exceptions and FatalError from its GL setup
        raise SetupError(f"offscreen rendering with MUJOCO_GL={backend or 'unset'} failed: {e}; "
                         "install the GL library it needs (Debian: libegl1 for egl, libosmesa6 for osmesa)") from e


def check_offscreen_rendering() -> None:
    """SetupError unless an offscreen renderer can start (tried on an empty model, before a run)."""
    offscreen_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()


def reach(arm: ArmSpec) -> float:
    """[m] how far any point of the arm gets from its first joint: the links' lengths and the tool
    offset added up, plus the link radius."""
    lengths = [np.linalg.norm(joint.origin) for joint in arm.joints[1:]] + [np.linalg.norm(arm.tool)]
    return float(sum(lengths)) + arm.link_radius


def framing_camera(model: mujoco.MjModel, arm: ArmSpec) -> mujoco.MjvCamera:
    """A free camera that sees the whole arm in any pose (see the module doc)."""
    radius = reach(arm)
    base = np.asarray(arm.joints[0].origin, dtype=float)
    bottom, top = 0.0, base[2] + radius
    half_height = (top - bottom) / 2
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (base[0], base[1], bottom + half_height)
    extent = math.hypot(radius, half_height) * FRAME_MARGIN
    camera.distance = extent / math.sin(math.radians(model.vis.global_.fovy) / 2)
    camera.azimuth = model.vis.global_.azimuth
    camera.elevation = model.vis.global_.elevation
    return camera


def write_png(path: Path, pixels: np.ndarray) -> None:
    """Write (height, width, 3) uint8 RGB `pixels` as a PNG file."""
    height, width, _ = pixels.shape
    raw = b"".join(b"\x00" + row.tobytes() for row in np.ascontiguousarray(pixels, dtype=np.uint8))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB, no interlace
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw))
                     + chunk(b"IEND", b""))
