"""An experiment script (experiments/NAME.py) loaded as a module for its tests; its own
imports (lab, the other scripts) resolve through pytest's pythonpath (pyproject.toml)."""

from __future__ import annotations

import importlib.util
from types import ModuleType

from picksim.provenance import ROOT


def load_script(name: str) -> ModuleType:
    """experiments/NAME.py, executed once as the module NAME."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
