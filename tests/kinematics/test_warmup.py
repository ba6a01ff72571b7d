"""The warm-up compiles every kernel a job uses, ahead of the job (what `pip install` and
`armctl compile` run), into a cache that later processes load from."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, cwd=REPO,
                          timeout=600, env=dict(os.environ, PYTHONPATH=str(REPO)), stdin=subprocess.DEVNULL)


def test_after_the_warm_up_no_job_compiles_a_kernel():
    """Every kernel signature the demos' planning and runs use was compiled by the warm-up."""
    done = python("""
        import importlib
        from numba.core.dispatcher import Dispatcher
        from armctl.cli import main
        from armctl.kinematics import compiled
        from armctl.kinematics.warmup import compile_kernels

        compile_kernels()
        modules = [importlib.import_module(f"armctl.{name}") for name in compiled.KERNEL_MODULES]
        kernels = {f"{m.__name__}.{k}": v for m in modules for k, v in vars(m).items() if isinstance(v, Dispatcher)}
        before = {name: set(kernel.signatures) for name, kernel in kernels.items()}
        for demo in ("wave", "pick-and-place", "openmanipulator-x"):
            assert main(["run", demo]) == 0, demo
        assert main(["check", "configs/arms/armctl-6.yaml", "configs/waypoints/wave.yaml"]) == 0
        new = {name: set(kernel.signatures) - before[name] for name, kernel in kernels.items()}
        print("NEW", {name: sorted(map(str, sigs)) for name, sigs in new.items() if sigs})
    """)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "NEW {}" in done.stdout, done.stdout[-3000:]


def test_a_second_process_loads_every_kernel_from_the_cache():
    warm = python("from armctl.kinematics.warmup import compile_kernels; compile_kernels()")
    assert warm.returncode == 0, warm.stderr[-3000:]
    again = python("""
        from armctl.kinematics.compiled import compile_notice
        from armctl.kinematics.warmup import compile_kernels

        said = []
        with compile_notice(said.append):
            compile_kernels()
        print("SAID", said)
    """)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "SAID []" in again.stdout


def test_armctl_compile_says_where_the_kernels_are():
    done = subprocess.run([sys.executable, "-m", "armctl", "compile"], capture_output=True, text=True, cwd=REPO,
                          timeout=600, env=dict(os.environ, PYTHONPATH=str(REPO)), stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("kinematics kernels ready in ") and "kernels-" in done.stdout
