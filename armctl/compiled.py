"""Compiled kernels: numba's `njit`, cached on disk, so each kernel compiles once per install.

Why numba: one IK solve is a few hundred floating-point operations spread over ~100 small
steps (candidates, branch choice, unwrapping, limits); numpy spends ~1 µs on each step for a
single sample, so a solve cost 150–2500 µs. The same steps written as loops over samples and
compiled cost ~1 µs per sample, for one sample or a million, from one copy of the math.
The first call of a kernel in a fresh install compiles it (seconds); later runs load it.
"""

from __future__ import annotations

import numba


def kernel(function):
    """`function` compiled with numba: cached, division by zero giving inf/NaN as numpy does."""
    return numba.njit(cache=True, error_model="numpy")(function)
