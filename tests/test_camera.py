import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.config import SceneConfig
from picksim.sim.bullet import pybullet
from picksim.sim.camera import (
    Camera,
    back_project,
    body_of_segmentation,
    camera_rig,
    linear_depth,
    project,
    projection_matrix,
    view_matrix,
)


def tilted_camera() -> Camera:
    return Camera(width=64, height=48, fov_deg=40.0, near=0.1, far=3.0,
                  position=(0.3, -0.2, 1.1), target=(0.0, 0.05, 0.0), up=(0.0, 1.0, 0.0),
                  color_noise=0.0, depth_noise=0.0)


@pytest.mark.parametrize("camera", [tilted_camera(), *camera_rig(SceneConfig())])
def test_matrices_equal_pybullets(camera):
    view = np.array(pybullet.computeViewMatrix(camera.position, camera.target, camera.up))
    proj = np.array(pybullet.computeProjectionMatrixFOV(camera.fov_deg, camera.aspect,
                                                        camera.near, camera.far))
    np.testing.assert_allclose(view_matrix(camera).flatten(order="F"), view, atol=1e-6)
    np.testing.assert_allclose(projection_matrix(camera).flatten(order="F"), proj, atol=1e-6)


def test_linear_depth_ends():
    np.testing.assert_allclose(linear_depth(np.array([0.0, 1.0]), 0.5, 2.0), [0.5, 2.0])


def test_back_project_straight_down_camera_hits_the_plane():
    camera = camera_rig(SceneConfig())[0]
    depth = np.full((camera.height, camera.width), 1.2)
    points = back_project(depth, camera)
    np.testing.assert_allclose(points[..., 2], 0.0, atol=1e-9)
    # The centre of the image lies under the camera; columns run along +x, rows along -y.
    mid = points[camera.height // 2 - 1:camera.height // 2 + 1,
                 camera.width // 2 - 1:camera.width // 2 + 1].mean(axis=(0, 1))
    np.testing.assert_allclose(mid[:2], camera.position[:2], atol=1e-9)
    assert points[0, -1, 0] > points[0, 0, 0] and points[0, 0, 1] > points[-1, 0, 1]
    half_height = 1.2 * np.tan(np.radians(camera.fov_deg) / 2)
    assert points[:, 0, 1].max() == pytest.approx(half_height * (1 - 1 / camera.height))


@given(u=st.floats(0, 63), v=st.floats(0, 47), d=st.floats(0.2, 2.9))
@settings(max_examples=100, deadline=None)
def test_project_inverts_back_project(u, v, d):
    camera = tilted_camera()
    depth = np.full((camera.height, camera.width), d)
    points = back_project(depth, camera)
    r, c = int(v), int(u)
    cols_rows = project(points[r, c][None], camera)[0]
    np.testing.assert_allclose(cols_rows, [c, r], atol=1e-6)


def test_segmentation_decoding():
    seg = np.array([-1, 5, 5 + (1 << 24), 7 + (3 << 24)])
    np.testing.assert_array_equal(body_of_segmentation(seg), [-1, 5, 5, 7])
