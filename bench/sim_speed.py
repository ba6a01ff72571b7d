"""Real-time factor of the MuJoCo simulation of each arm preset, headless.

Two ways to advance 10 s of simulated time on the same model, in the same run:
- ``mj_step``: MuJoCo stepping in bulk, the ceiling;
- ``backend``: `MujocoBackend` as the controller drives it, one command / wait_until / read
  cycle at 100 Hz, the targets moving on a sine so the servos work.
The ratio backend / mj_step is the price of the Python layer. Target: backend >= 100x.
Times are the thread's CPU time (MuJoCo steps in the calling thread), so other work on a
shared machine does not skew them; wall-clock factors are reported beside them.

Run from the repository root: ``python -m bench.sim_speed [--quick]`` (--quick: 2 s, one
repeat, a smoke run). Prints a table and writes bench/results/sim_speed.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import mujoco
import numpy as np

from armctl.config import find_arm, load_arm
from armctl.hardware.mujoco.backend import MujocoBackend
from armctl.scene.model import build_model

PRESETS = ("armctl-4", "armctl-6", "openmanipulator-x")
SIM_SECONDS = 10.0
CONTROL_RATE = 100.0  # [Hz]
REPEATS = 3  # best of
TARGET = 100.0  # real-time factor the backend should reach
RESULTS = Path(__file__).resolve().parent / "results" / "sim_speed.json"


def _sine_targets(arm, t: float) -> np.ndarray:
    """(n,) targets [rad]: 0.3 rad sines about mid-range, inside the limits."""
    lower, upper = arm.limits.T
    middle, swing = (lower + upper) / 2, np.minimum(0.3, (upper - lower) / 4)
    phases = np.arange(len(arm.joints))
    return middle + swing * np.sin(2 * np.pi * 0.5 * t + phases)


class Clocks:
    """CPU time of this thread and wall time, started together."""

    def __init__(self):
        self.cpu, self.wall = time.thread_time(), time.perf_counter()

    def factors(self, sim_seconds: float) -> tuple[float, float]:
        """(simulated s per CPU s, simulated s per wall s) since construction."""
        return (sim_seconds / (time.thread_time() - self.cpu), sim_seconds / (time.perf_counter() - self.wall))


def bulk_rtf(arm, seconds: float) -> tuple[float, float]:
    """Real-time factors (CPU, wall), `seconds` of mj_step in one call."""
    model = build_model(arm)
    data = mujoco.MjData(model)
    data.ctrl[:] = _sine_targets(arm, 0.0)
    steps = round(seconds / model.opt.timestep)
    clocks = Clocks()
    mujoco.mj_step(model, data, steps)
    return clocks.factors(seconds)


def backend_rtf(arm, seconds: float) -> tuple[float, float]:
    """Real-time factors (CPU, wall), `seconds` through MujocoBackend at CONTROL_RATE."""
    with MujocoBackend(arm) as sim:
        sim.set_positions(_sine_targets(arm, 0.0))
        sim.enable()
        cycles = round(seconds * CONTROL_RATE)
        clocks = Clocks()
        for k in range(1, cycles + 1):
            t = k / CONTROL_RATE
            sim.command(_sine_targets(arm, t))
            sim.wait_until(t)
            sim.read()
        return clocks.factors(seconds)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(prog="python -m bench.sim_speed", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 s of simulation, one repeat (a smoke run)")
    args = parser.parse_args(argv)
    seconds, repeats = (2.0, 1) if args.quick else (SIM_SECONDS, REPEATS)
    rows = []
    for name in PRESETS:
        arm = load_arm(find_arm(name))
        bulk = max(bulk_rtf(arm, seconds) for _ in range(repeats))  # best CPU factor, with its wall factor
        through = max(backend_rtf(arm, seconds) for _ in range(repeats))
        timestep = build_model(arm).opt.timestep
        rows.append({"preset": name, "joints": len(arm.joints), "timestep_s": timestep,
                     "mj_step_rtf": round(bulk[0], 1), "backend_rtf": round(through[0], 1),
                     "backend_over_mj_step": round(through[0] / bulk[0], 3),
                     "mj_step_rtf_wall": round(bulk[1], 1), "backend_rtf_wall": round(through[1], 1),
                     "meets_target": through[0] >= TARGET})
    result = {"benchmark": "sim_speed", "quick": args.quick, "sim_seconds": seconds, "control_rate_hz": CONTROL_RATE,
              "target_rtf": TARGET, "mujoco": mujoco.__version__, "python": platform.python_version(),
              "machine": platform.machine(), "rows": rows}
    print("real-time factors, simulated s per CPU s (per wall s in brackets)")
    print(f"{'preset':<20}{'joints':>7}{'dt [ms]':>9}{'mj_step x':>16}{'backend x':>16}{'ratio':>8}  target")
    for r in rows:
        print(f"{r['preset']:<20}{r['joints']:>7}{r['timestep_s'] * 1e3:>9g}"
              f"{r['mj_step_rtf']:>8.0f} ({r['mj_step_rtf_wall']:>4.0f}){r['backend_rtf']:>9.0f} "
              f"({r['backend_rtf_wall']:>4.0f}){r['backend_over_mj_step']:>8.2f}  "
              f"{'ok' if r['meets_target'] else 'MISSED'} (>= {TARGET:g}x)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {RESULTS}")
    return result


if __name__ == "__main__":
    main()
