"""`armctl compile`: compile the kinematics kernels now, into the kernel cache.

`pip install` does this already; run it after an install that could not (a wheel built on
another machine, a read-only cache directory at install time), so that no job pauses for it.
"""

from __future__ import annotations

import sys

from armctl.cli.common import EXIT_BAD_INPUT, EXIT_OK

NAME = "compile"
HELP = "compile the kinematics kernels ahead (pip install does it; otherwise the first job pauses for it)"


def add_arguments(parser) -> None:
    pass


def run(args) -> int:
    from armctl.kinematics.compiled import CACHE_DIR
    from armctl.kinematics.warmup import compile_kernels

    seconds = compile_kernels()
    if not CACHE_DIR:
        print("armctl compile: no writable cache directory (set NUMBA_CACHE_DIR to one): every process "
              "compiles the kernels again", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"kinematics kernels ready in {seconds:.1f} s, cached in {CACHE_DIR}")
    return EXIT_OK
