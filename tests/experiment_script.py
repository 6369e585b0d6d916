"""An experiment script (experiments/NAME.py, or a room's) loaded as a module for its tests; its own
imports (lab, the other scripts) resolve through pytest's pythonpath (pyproject.toml)."""

from __future__ import annotations

import importlib.util
from types import ModuleType

from picksim.provenance import ROOT


def load_script(name: str) -> ModuleType:
    """experiments/NAME.py (NAME may hold a room, as release/ship_weights), executed once as
    the module of its file's name."""
    spec = importlib.util.spec_from_file_location(name.rpartition("/")[2],
                                                  ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
