"""The fixed-rate control loop that executes a plan on a backend, its run log and progress.

Owns `run` and `SafetyLimits` (`loop`), the sinks it feeds every cycle (`runlog.RunSink`), the
CSV run log and `RunSummary` (`runlog`) and the progress display (`progress`); the other sinks
(MCAP, Rerun, video) live in `armctl.views`, above, and are passed in. Talks to any object with the `armctl.hardware.Backend`
methods, so it imports no backend; imports `armctl.errors` only (plans and arms are passed in).
"""

from armctl.control.loop import DEFAULT_RATE, SafetyLimits, run
from armctl.control.runlog import RunSummary

__all__ = ["run", "SafetyLimits", "RunSummary", "DEFAULT_RATE"]
