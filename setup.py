"""The build step armctl adds to setuptools' (pyproject.toml holds everything else).

After the package is built, its kinematics kernels are compiled into the user's kernel cache
(`python -m armctl.kinematics.warmup`, run on the built copy), so that the first job after
`pip install .` does not pause for about a minute and a half to compile them: the wait is
part of the install. The cache is named by the kernels' source, numba's and Python's
versions, so it serves the installed package and a source tree of the same sources alike.
Set ARMCTL_COMPILE_AT_INSTALL=0 to skip it (then the first job, or `armctl compile`, does it).
A failure here does not fail the install: the first job compiles instead, and says so.
"""

import os
import subprocess
import sys

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyAndCompileKernels(build_py):
    def run(self):
        super().run()
        if os.environ.get("ARMCTL_COMPILE_AT_INSTALL", "1") == "0" or self.dry_run:
            return
        built = os.path.abspath(self.build_lib)
        # pip's isolated build environment reaches the child through PYTHONPATH: keep it, the built copy first
        path = os.pathsep.join(p for p in (built, os.environ.get("PYTHONPATH", "")) if p)
        done = subprocess.run([sys.executable, "-m", "armctl.kinematics.warmup"], cwd=built,
                              env=dict(os.environ, PYTHONPATH=path), check=False)
        if done.returncode:
            self.warn("armctl: compiling the kinematics kernels at install failed; the first job will compile "
                      "them (or run `armctl compile`)")


setup(cmdclass={"build_py": BuildPyAndCompileKernels})
