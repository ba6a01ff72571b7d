"""The optional packages (`pip install 'armctl[viz]'` for the views, `'armctl[remote]'` for `armctl
serve` and its clients) and the check that they are there."""

from __future__ import annotations

import importlib

from armctl.errors import SetupError

# import name -> distribution on PyPI
PACKAGES = {"mcap": "mcap", "mcap_ros2": "mcap-ros2-support", "rerun": "rerun-sdk", "av": "av",
            "matplotlib": "matplotlib", "zenoh": "eclipse-zenoh"}


def require(what: str, *modules: str, extra: str = "viz") -> None:
    """SetupError naming `what` (an option or command) and the install line of `extra` unless every
    one of `modules` (import names, keys of PACKAGES) imports."""
    missing = []
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError:  # also a module blocked with sys.modules[name] = None
            missing.append(PACKAGES[module])
    if missing:
        raise SetupError(f"{what} needs {' and '.join(missing)}, not installed: pip install 'armctl[{extra}]'")
