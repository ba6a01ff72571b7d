"""The benchmarks run (`python -m bench --quick`): a smoke test, as ruckig runs its examples.

Speed is never asserted here — a missed target shows in the bench's own table and exit
status — but a bench that no longer runs (an API it uses changed) fails this test.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# Benches that drive a plan in real time over `armctl emulate` (a minute or more even --quick):
# only imported here, so the suite keeps to its five minutes; run them by hand.
OVER_THE_BUS = ("bus_cycle", "bus_latency")


def test_every_bench_runs_quick_and_writes_its_results():
    from bench.__main__ import bench_modules

    every = bench_modules()
    assert {"rotation_speed", "curves_speed", "ik_speed", "sim_speed", "loop_overhead", "bus_cycle"} <= set(every)
    names = [name for name in every if name not in OVER_THE_BUS]
    result = subprocess.run([sys.executable, "-m", "bench", "--quick", *names], capture_output=True, text=True,
                            cwd=REPO, timeout=300, stdin=subprocess.DEVNULL)
    assert "Traceback" not in result.stdout + result.stderr, result.stdout[-3000:] + result.stderr[-3000:]
    for name in names:
        assert f"== bench.{name}" in result.stdout
        written = json.loads((REPO / "bench" / "results" / f"{name}.json").read_text())
        assert written.get("benchmark", name) == name and written["rows"], name


def test_the_benches_over_the_bus_import_and_have_a_main():
    import importlib

    for name in OVER_THE_BUS:
        assert callable(importlib.import_module(f"bench.{name}").main), name
