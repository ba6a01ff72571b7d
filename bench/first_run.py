"""The first run after a fresh install against the second: does the first one stall?

What a new user does, in one script: a clean copy of this repository's HEAD, a fresh venv,
`pip install .`, then `armctl run wave.yaml` twice and `armctl run pick-and-place.yaml`
(tool targets) twice, with an empty kernel cache (a fresh XDG_CACHE_HOME, no NUMBA_CACHE_DIR).
Cold and warm wall times stand beside each other; target: a first run at most 5 s longer
than the second. The same is measured once more with the install-time compile switched off
(ARMCTL_COMPILE_AT_INSTALL=0): what the first run costs when it has to compile.

    python -m bench.first_run            # several minutes: two installs, two compiles
    python -m bench.first_run --quick    # the runs only, in this environment (warm): a smoke test
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench import format_table, write_results, Row

REPO = Path(__file__).resolve().parents[1]
JOBS = ("configs/waypoints/wave.yaml", "configs/waypoints/pick-and-place.yaml")
TARGET_EXTRA = 5.0  # [s] a first run may take this much longer than the second


def timed(command: list[str], cwd: Path, env: dict) -> float:
    """Wall seconds of `command`; RuntimeError with its output if it fails."""
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    if done.returncode:
        raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}):\n{done.stdout[-2000:]}{done.stderr[-2000:]}")
    return seconds


def fresh_install(workdir: Path, compile_at_install: bool) -> tuple[Path, dict, float]:
    """A clean copy of HEAD in workdir/src, a venv with it installed; (src, env, install seconds)."""
    source = workdir / "src"
    subprocess.run(["git", "clone", "--quiet", str(REPO), str(source)], check=True)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH", "VIRTUAL_ENV")}
    env["XDG_CACHE_HOME"] = str(workdir / "cache")  # no kernel cache yet
    env["ARMCTL_COMPILE_AT_INSTALL"] = "1" if compile_at_install else "0"
    subprocess.run([sys.executable, "-m", "venv", str(workdir / "venv")], check=True)
    env["PATH"] = f"{workdir / 'venv' / 'bin'}{os.pathsep}{env['PATH']}"
    install = timed([str(workdir / "venv" / "bin" / "pip"), "install", "--quiet", "."], source, env)
    return source, env, install


def job_times(source: Path, env: dict, armctl: list[str], jobs=JOBS) -> list[Row]:
    rows = []
    for job in jobs:
        first, second = (timed([*armctl, "run", job], source, env) for _ in range(2))
        extra = first - second
        rows.append(Row(Path(job).stem, "first run", first, "s", note=f"second {second:.2f} s, first {extra:+.2f} s "
                        f"({'ok' if extra <= TARGET_EXTRA else 'MISSED'}: <= {TARGET_EXTRA:g} s)"))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.first_run", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only time the first job here, warm (a smoke test)")
    args = parser.parse_args(argv)
    rows = []
    if args.quick:
        env = dict(os.environ, PYTHONPATH=str(REPO))
        rows += job_times(REPO, env, [sys.executable, "-m", "armctl"], jobs=JOBS[:1])
    else:
        for compile_at_install in (True, False):
            with tempfile.TemporaryDirectory(prefix="armctl-first-run-") as workdir:
                source, env, install = fresh_install(Path(workdir), compile_at_install)
                how = "compile at install" if compile_at_install else "ARMCTL_COMPILE_AT_INSTALL=0"
                rows.append(Row("pip install .", how, install, "s"))
                rows += [row._replace(implementation=f"{row.implementation}, {how}")
                         for row in job_times(source, env, [str(Path(workdir) / "venv" / "bin" / "armctl")])]
    print(format_table("== first run vs second, fresh venv, empty kernel cache" if not args.quick
                       else "== first run vs second (--quick: this environment, warm)", rows))
    write_results("first_run", rows, quick=args.quick)
    missed = [r for r in rows if "MISSED" in r.note and "COMPILE_AT_INSTALL=0" not in r.implementation]
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
