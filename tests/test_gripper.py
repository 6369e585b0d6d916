import math

import numpy as np

from picksim.robot.gripper import CUP_PITCH, CUPS, TOOL_HALF_WIDTH, cup_offsets, cup_radius_px


def test_cups_sit_on_a_centred_square_grid_that_turns_with_the_tool():
    offsets = cup_offsets(0.0)
    assert offsets.shape == (CUPS, 2)
    np.testing.assert_allclose(offsets.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(offsets[4], 0.0, atol=1e-12)  # cup 4 is the middle one
    gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=2)
    assert np.isclose(gaps[gaps > 1e-9].min(), CUP_PITCH)
    turned = cup_offsets(math.radians(30))
    np.testing.assert_allclose(np.linalg.norm(turned, axis=1), np.linalg.norm(offsets, axis=1))


def test_every_cup_lies_under_the_plate():
    assert np.abs(cup_offsets(0.0)).max() < TOOL_HALF_WIDTH


def test_cup_radius_in_pixels():
    assert cup_radius_px(0.0025) == 4.8
