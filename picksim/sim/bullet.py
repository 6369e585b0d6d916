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


def _rows(tag: str, values: np.ndarray) -> str:
    """OBJ lines `tag a b c` of an (N, k) array, at full double precision."""
    return "\n".join(f"{tag} " + " ".join(repr(float(x)) for x in row)
                     for row in np.asarray(values, np.float64))


class BulletSim:
    """One DIRECT (headless) physics client and the scratch folder its textures need."""

    def __init__(self, time_step: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        with _quiet_stdout():
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.time_step = time_step
        self._gravity = gravity
        self._scratch = tempfile.TemporaryDirectory(prefix="picksim-tex-")
        self._textures = 0
        self._meshes = 0
        self.reset()

    def reset(self) -> None:
        """Remove every body, and the mesh files of the last scene, so that a new scene
        starts from nothing."""
        self.client.resetSimulation()
        for path in Path(self._scratch.name).glob("mesh*.obj"):
            path.unlink()
        # No file caching: every mesh file is read once (visual_mesh), keeping none.
        self.client.setPhysicsEngineParameter(fixedTimeStep=self.time_step,
                                              deterministicOverlappingPairs=1,
                                              enableFileCaching=0)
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

    def visual_mesh(self, vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray,
                    normals: np.ndarray) -> int:
        """A textured visual shape from arrays. It goes through an OBJ file: PyBullet keeps
        a reference to every list passed as `vertices=` and never frees it (about 8 MB a
        tote, which filled the memory of a data-set worker after 1200 scenes). Collision
        hulls still take points (a file needs faces; they leak about 1.5 MB a tote)."""
        lines = [_rows("v", vertices), _rows("vt", uvs), _rows("vn", normals)]
        corners = np.asarray(faces).reshape(-1, 3) + 1
        lines.append("\n".join("f " + " ".join(f"{k}/{k}/{k}" for k in face)
                                for face in corners.tolist()))
        # The file lives until the next reset: PyBullet reads it again when the body is made.
        self._meshes += 1
        path = Path(self._scratch.name) / f"mesh{self._meshes}.obj"
        path.write_text("\n".join(lines) + "\n")
        return self.client.createVisualShape(self.client.GEOM_MESH, fileName=str(path),
                                             rgbaColor=[1, 1, 1, 1])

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
