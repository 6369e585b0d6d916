"""Cameras as data, their OpenGL matrices, depth linearisation and back-projection.

Everything here but `render` is plain numpy, so tests can feed it by hand (the way of
ravens' camera code). Matrices are 4 x 4 numpy arrays in the OpenGL convention; PyBullet
takes them flattened column-major.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from picksim.config import SceneConfig
from picksim.sim.bullet import BulletSim, pybullet

LIGHT_DIRECTION = (0.4, 0.25, 1.0)  # a high, slightly oblique key light over the cell
# No shadow pass: it doubles render time (85 vs 47 ms at 320 x 240) and picking cells light
# their totes diffusely from above.


@dataclass(frozen=True)
class Camera:
    """A pinhole RGB-D camera: intrinsics, pose and noise."""

    width: int
    height: int
    fov_deg: float  # vertical field of view
    near: float
    far: float
    position: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    color_noise: float  # std, 0-255 units
    depth_noise: float  # std, metres

    @property
    def aspect(self) -> float:
        return self.width / self.height


@dataclass(frozen=True)
class CameraImage:
    """What one camera saw: colour, metric depth along the view axis, PyBullet's segmentation."""

    color: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres
    segmentation: np.ndarray  # (H, W) int32: body id + ((link + 1) << 24), -1 for nothing


def camera_rig(config: SceneConfig) -> tuple[Camera, Camera]:
    """Two cameras above the tote, either side of its centre along x, looking straight down."""
    cams = []
    for side in (-1.0, 1.0):
        x = side * config.camera_offset
        cams.append(Camera(width=config.camera_width, height=config.camera_height_px,
                           fov_deg=config.camera_fov_deg, near=config.camera_near,
                           far=config.camera_far, position=(x, 0.0, config.camera_height),
                           target=(x, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                           color_noise=config.color_noise, depth_noise=config.depth_noise))
    return cams[0], cams[1]


def view_matrix(camera: Camera) -> np.ndarray:
    """World -> eye transform of a look-at camera (eye looks down its -z axis)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in
                       (camera.position, camera.target, camera.up))
    z = eye - target
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = x, y, z
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def projection_matrix(camera: Camera) -> np.ndarray:
    """OpenGL perspective projection (the one PyBullet's computeProjectionMatrixFOV builds)."""
    f = 1.0 / np.tan(np.radians(camera.fov_deg) / 2)
    n, fa = camera.near, camera.far
    return np.array([
        [f / camera.aspect, 0, 0, 0],
        [0, f, 0, 0],
        [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)],
        [0, 0, -1, 0],
    ])


def linear_depth(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric depth from PyBullet's non-linear depth buffer values in [0, 1]."""
    return far * near / (far - (far - near) * buffer)


def back_project(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """World points (H, W, 3) of every pixel of a metric depth image."""
    h, w = depth.shape
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    tan_half = np.tan(np.radians(camera.fov_deg) / 2)
    x_ndc = 2 * (cols + 0.5) / w - 1
    y_ndc = 1 - 2 * (rows + 0.5) / h
    eye = np.stack([x_ndc * depth * tan_half * camera.aspect, y_ndc * depth * tan_half,
                    -depth, np.ones_like(depth)], axis=-1)
    world = eye @ np.linalg.inv(view_matrix(camera)).T
    return world[..., :3]


def project(points: np.ndarray, camera: Camera) -> np.ndarray:
    """Pixel coordinates (col, row) of world points (N, 3); the inverse of back_project."""
    homogeneous = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    clip = homogeneous @ (projection_matrix(camera) @ view_matrix(camera)).T
    ndc = clip[:, :2] / clip[:, 3:4]
    cols = (ndc[:, 0] + 1) / 2 * camera.width - 0.5
    rows = (1 - ndc[:, 1]) / 2 * camera.height - 0.5
    return np.stack([cols, rows], axis=1)


def render(sim: BulletSim, camera: Camera, rng: np.random.Generator) -> CameraImage:
    """Render one camera with PyBullet's CPU renderer and add sensor noise from `rng`."""
    _, _, rgba, depth_buffer, seg = sim.client.getCameraImage(
        camera.width, camera.height,
        viewMatrix=view_matrix(camera).flatten(order="F").tolist(),
        projectionMatrix=projection_matrix(camera).flatten(order="F").tolist(),
        lightDirection=LIGHT_DIRECTION, shadow=0, renderer=pybullet.ER_TINY_RENDERER,
        flags=pybullet.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX)
    shape = (camera.height, camera.width)
    rgb = np.asarray(rgba, dtype=np.float64).reshape(*shape, 4)[..., :3]
    rgb = rgb + rng.normal(0.0, camera.color_noise, rgb.shape)
    depth = linear_depth(np.asarray(depth_buffer, dtype=np.float64).reshape(shape),
                         camera.near, camera.far)
    depth = depth + rng.normal(0.0, camera.depth_noise, shape)
    return CameraImage(color=np.clip(np.rint(rgb), 0, 255).astype(np.uint8),
                       depth=depth.astype(np.float32),
                       segmentation=np.asarray(seg, dtype=np.int32).reshape(shape))


def body_of_segmentation(segmentation: np.ndarray) -> np.ndarray:
    """Body ids from a segmentation buffer rendered with the link index (-1 stays -1)."""
    return np.where(segmentation < 0, -1, segmentation & ((1 << 24) - 1))
