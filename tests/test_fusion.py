import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.config import SceneConfig
from picksim.sim.fusion import TopDownGrid, fuse, heightmap

GRID = TopDownGrid(x_min=0.0, y_max=0.03, pixel_size=0.01, rows=3, cols=4)


def cell_centre(row: int, col: int) -> tuple[float, float]:
    x, y = GRID.pixel_to_tote(np.array(row), np.array(col))
    return float(x), float(y)


def test_pixel_map_of_the_default_grid():
    grid = TopDownGrid.from_config(SceneConfig())
    assert (grid.rows, grid.cols) == (160, 240)
    x, y = grid.pixel_to_tote(np.array([0, 159]), np.array([0, 239]))
    np.testing.assert_allclose(x, [-0.29875, 0.29875])
    np.testing.assert_allclose(y, [0.19875, -0.19875])


@given(row=st.integers(0, 159), col=st.integers(0, 239))
@settings(max_examples=200, deadline=None)
def test_pixel_map_round_trip(row, col):
    grid = TopDownGrid.from_config(SceneConfig())
    x, y = grid.pixel_to_tote(np.array(row), np.array(col))
    assert grid.tote_to_pixel(x, y) == (row, col)


def test_top_point_wins_within_one_camera():
    x, y = cell_centre(1, 2)
    points = np.array([[x, y, 0.05], [x + 0.001, y, 0.20], [x, y - 0.002, 0.10]])
    colors = np.array([[10, 10, 10], [200, 0, 0], [0, 0, 200]], dtype=float)
    labels = np.array([1, 2, 3])
    hm = heightmap(points, colors, labels, GRID)
    assert hm.height[1, 2] == 0.20 and hm.labels[1, 2] == 2
    np.testing.assert_array_equal(hm.color[1, 2], [200, 0, 0])
    assert hm.valid.sum() == 1


def test_points_off_the_grid_are_dropped():
    hm = heightmap(np.array([[-0.01, 0.01, 0.1], [0.05, 0.01, 0.1]]), np.zeros((2, 3)),
                   np.array([1, 1]), GRID)
    assert not hm.valid.any()


def test_fusion_takes_max_height_mean_colour_and_fills_holes():
    # Camera A sees every cell of row 0 at 1 cm; camera B sees cell (0, 1) at 3 cm.
    xs = [cell_centre(0, c) for c in range(4)]
    a = heightmap(np.array([[x, y, 0.01] for x, y in xs]), np.full((4, 3), 100.0),
                  np.array([1, 1, 1, 1]), GRID)
    x, y = xs[1]
    b = heightmap(np.array([[x, y, 0.03]]), np.array([[200.0, 0.0, 0.0]]), np.array([2]), GRID)
    view = fuse([a, b])
    assert view.height[0, 1] == 0.03 and view.labels[0, 1] == 2
    np.testing.assert_allclose(view.color[0, 1], [150.0, 50.0, 50.0])
    np.testing.assert_allclose(view.color[0, 0], [100.0, 100.0, 100.0])
    assert view.observed[0].all() and not view.observed[1:].any()
    # Unseen cells copy their nearest seen cell: (1, 1) and (2, 1) lie under (0, 1).
    assert view.height[2, 1] == 0.03 and view.labels[1, 1] == 2
    assert view.height[2, 3] == 0.01
