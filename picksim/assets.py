"""Where the product's own files lie: the arm, the shipped weights. Every module that
reads one of them takes its path from here, so that the files move in one place."""

from __future__ import annotations

from pathlib import Path

ASSETS = Path(__file__).resolve().parents[1] / "assets"
ARM_URDF = ASSETS / "irb1300_suction.urdf"
WEIGHTS_DIR = ASSETS / "weights"
