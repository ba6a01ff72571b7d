"""The optional packages of the views (`pip install 'armctl[viz]'`) and the check that they are there."""

from __future__ import annotations

import importlib

from armctl.errors import SetupError

INSTALL = "pip install 'armctl[viz]'"
# import name -> distribution on PyPI
PACKAGES = {"mcap": "mcap", "mcap_ros2": "mcap-ros2-support", "rerun": "rerun-sdk", "av": "av",
            "matplotlib": "matplotlib"}


def require(what: str, *modules: str) -> None:
    """SetupError naming `what` (an option or command) and the install line unless every one of
    `modules` (import names, keys of PACKAGES) imports."""
    missing = []
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError:  # also a module blocked with sys.modules[name] = None
            missing.append(PACKAGES[module])
    if missing:
        raise SetupError(f"{what} needs {' and '.join(missing)}, not installed: {INSTALL}")
