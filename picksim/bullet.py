"""The one owner of a PyBullet client.

Every simulation object talks to PyBullet through a `BulletSim`, never through the
module-level `pybullet` state, so that several simulations can live in one process
without interfering (the pattern of panda-gym's `pybullet.py`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level output: PyBullet prints its build time and argv on import and connect."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            yield
            ctypes.CDLL(None).fflush(None)  # C's buffered output must go to /dev/null too
    finally:
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


with _quiet_stdout():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient


class BulletSim:
    """One DIRECT (headless) physics client and the scratch folder its textures need."""

    def __init__(self, time_step: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        with _quiet_stdout():
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.time_step = time_step
        self._gravity = gravity
        self.reset()
        self._scratch = tempfile.TemporaryDirectory(prefix="picksim-tex-")
        self._textures = 0

    def reset(self) -> None:
        """Remove every body, so that a new scene starts from nothing."""
        self.client.resetSimulation()
        self.client.setPhysicsEngineParameter(fixedTimeStep=self.time_step,
                                              deterministicOverlappingPairs=1)
        self.client.setGravity(0.0, 0.0, self._gravity)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.client.stepSimulation()

    def load_texture(self, rgb: np.ndarray) -> int:
        """Register an RGB uint8 image as a texture (PyBullet only reads textures from files)."""
        self._textures += 1
        path = Path(self._scratch.name) / f"tex{self._textures}.bmp"  # BMP: no compression cost
        cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        texture = self.client.loadTexture(str(path))
        path.unlink()  # loaded into memory; thousands of scenes must not fill the disk
        return texture

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None
        self._scratch.cleanup()

    def __enter__(self) -> BulletSim:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
