"""Compiled kernels: numba's `njit`, cached on disk, so each kernel compiles once per install.

Why numba: one IK solve is a few hundred floating-point operations spread over ~100 small
steps (candidates, branch choice, unwrapping, limits); numpy spends ~1 µs on each step for a
single sample, so a solve cost 150–2500 µs. The same steps written as loops over samples and
compiled cost ~1 µs per sample, for one sample or a million, from one copy of the math.

The first use of a kernel in a fresh install compiles it (seconds; all of them, about half a
minute); later runs load it. numba checks only a kernel's own file for changes, but kernels
inline kernels from other modules, so the cache lives in a directory named by a hash of every
kernel module's source (`CACHE_DIR`; `KERNEL_MODULES`, with `armctl.rotation.formulas`, whose
functions are compiled as kernels too): any edit or upgrade starts a fresh cache.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

import numba

# every module a kernel's source comes from, dotted under armctl/: the kinematics kernels and the
# formulas they share with numpy code
KERNEL_MODULES = ("kinematics.compiled", "kinematics.scalar_ops", "kinematics.chain", "kinematics.branch_choice",
                  "kinematics.group_ik", "kinematics.reach", "kinematics.spherical_ik", "kinematics.planar_ik",
                  "rotation.formulas")


def _cache_dir() -> str:
    """The first writable of: $NUMBA_CACHE_DIR, the package's __pycache__, the user's cache
    directory, the temporary directory — each with kernels-<source hash>; "" if none is."""
    here, package = Path(__file__).parent, Path(__file__).parents[1]
    try:
        digest = hashlib.sha256(b"".join((package / f"{name.replace('.', '/')}.py").read_bytes()
                                         for name in KERNEL_MODULES)).hexdigest()
    except OSError:  # no source files to hash (e.g. imported from a zip): compile in every process
        return ""
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "armctl"
    roots = [Path(numba.config.CACHE_DIR)] if numba.config.CACHE_DIR else []
    for root in (*roots, here / "__pycache__", user_cache, Path(tempfile.gettempdir()) / "armctl"):
        path = root / f"kernels-{digest[:16]}"
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(path, os.W_OK):
            return str(path)
    return ""


CACHE_DIR = _cache_dir()


def kernel(function):
    """`function` compiled with numba on first call: cached in CACHE_DIR, division by zero
    giving inf/NaN as numpy does."""
    if not CACHE_DIR:
        return numba.njit(cache=False, error_model="numpy")(function)
    others = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR  # where this kernel's cache lives, chosen now; others' are theirs
    try:
        return numba.njit(cache=True, error_model="numpy")(function)
    finally:
        numba.config.CACHE_DIR = others


def compiled_yet(*kernels: str) -> bool:
    """True when every named kernel ("group_ik.solve_arm") has a compiled copy in CACHE_DIR."""
    return bool(CACHE_DIR) and all(any(Path(CACHE_DIR).rglob(f"{name}-*.nbi")) for name in kernels)


def announce_first_compile(*kernels: str) -> None:
    """Say on stderr, before a run compiles the named kernels (the first run of an install that
    uses them), why it pauses."""
    if not compiled_yet(*kernels):
        print("armctl: compiling the kinematics kernels (once per install, up to half a minute)",
              file=sys.stderr, flush=True)
