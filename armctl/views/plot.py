"""`armctl plot`: commanded vs measured angle per joint of a run log, the tracking error beneath.

Reads the CSV log (`control.runlog`) or the MCAP log (`views.mcap_log`); the MCAP log also
knows the waypoint times, drawn as vertical lines with their labels (a CSV log does not carry
them). Angles are drawn in degrees.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armctl.control.runlog import read_run_log
from armctl.errors import InputError

SUFFIXES = (".csv", ".mcap")


def read_log(path: str | Path):
    """(LoggedRun, [(waypoint label, time [s])]) of a .csv or .mcap run log."""
    path = Path(path)
    if path.suffix == ".mcap":
        from armctl.views.mcap_log import read_mcap_log

        logged = read_mcap_log(path)
        return logged.run, logged.waypoints
    if path.suffix == ".csv":
        return read_run_log(path), []
    raise InputError(f"{path}: expected a run log ending in {' or '.join(SUFFIXES)}")


def plot_log(path: str | Path, out: str | Path | None = None, *, show: bool = False) -> int:
    """Draw the run log `path` into the PNG `out` and/or a window (`show`); the number of cycles."""
    import matplotlib

    if not show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run, waypoints = read_log(path)
    n = len(run.joint_names)
    fig, axes = plt.subplots(n + 1, 1, sharex=True, figsize=(9, 2.0 * n + 2.5), squeeze=False)
    axes = axes[:, 0]
    error = np.degrees(run.command - run.measured)
    for j, name in enumerate(run.joint_names):
        axis = axes[j]
        color = f"C{j % 10}"  # one colour a joint, the same in its axis and in the error axis
        axis.plot(run.t, np.degrees(run.command[:, j]), color=color, ls="--", lw=1.2, label="commanded")
        axis.plot(run.t, np.degrees(run.measured[:, j]), color=color, lw=1.0, label="measured")
        axis.set_ylabel(f"{name} [deg]", fontsize="small")
        axes[n].plot(run.t, error[:, j], color=color, lw=1.0, label=name)
    axes[0].legend(loc="best", fontsize="small")
    axes[n].set_ylabel("command − measured [deg]", fontsize="small")
    axes[n].legend(loc="best", fontsize="small", ncol=min(n, 4))
    axes[n].set_xlabel("time [s]")
    for label, time in waypoints:
        for axis in axes:
            axis.axvline(time, color="0.8", lw=0.8, zorder=0)
        axes[0].annotate(label, (time, 1.0), xycoords=("data", "axes fraction"), fontsize="x-small",
                         rotation=90, va="bottom", ha="center")
    fig.suptitle(f"{Path(path).name}: {len(run.t)} cycles", y=0.995)
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=100)
    if show:
        plt.show()
    plt.close(fig)
    return len(run.t)
