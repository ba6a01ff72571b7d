"""The run logs a list of file names asks for, each format from its file's extension."""

from __future__ import annotations

from pathlib import Path

from armctl.control.runlog import RunLog
from armctl.errors import InputError
from armctl.views.extras import require

LOG_FORMATS = {".csv": "CSV (t, <joint>_cmd, <joint>_meas with units)", ".mcap": "MCAP of ROS 2 messages"}
NEEDS = {".csv": (), ".mcap": ("mcap", "mcap_ros2")}  # import names of the packages each format needs


def check_log_path(option: str, path: str) -> None:
    """InputError for an extension no log has, SetupError when its packages are missing."""
    suffix = Path(path).suffix.lower()
    if suffix not in LOG_FORMATS:
        raise InputError(f"{option} {path}: expected a file ending in "
                         + ", ".join(f"{s} ({what})" for s, what in LOG_FORMATS.items()))
    require(f"{option} {path}", *NEEDS[suffix])


def log_sinks(paths, arm, version: str) -> list:
    """One `control.runlog.RunSink` a path: RunLog for .csv, McapLog for .mcap (`arm`: the ArmSpec)."""
    sinks = []
    for path in paths:
        if Path(path).suffix.lower() == ".mcap":
            from armctl.views.mcap_log import McapLog

            sinks.append(McapLog(path, arm, version))
        else:
            sinks.append(RunLog(path))
    return sinks
