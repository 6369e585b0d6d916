import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.robot.seal import SealLimits, cup_ray_pattern, fit_plane, seal_test

RIM, INTERIOR = cup_ray_pattern(0.012)


def surface(height_of_xy, bodies=None):
    rim = np.column_stack([RIM, [height_of_xy(x, y) for x, y in RIM]])
    interior = np.column_stack([INTERIOR, [height_of_xy(x, y) for x, y in INTERIOR]])
    ids = np.full(len(RIM), 7) if bodies is None else bodies
    return rim, ids, interior


def test_flat_top_of_one_bag_seals():
    rim, ids, interior = surface(lambda x, y: 0.10)
    assert seal_test(rim, ids, interior, lip_height=0.095).reason == "sealed"
    assert seal_test(rim, ids, interior, lip_height=0.095).body == 7


def test_cup_straddling_two_flush_bags_does_not_seal():
    bodies = np.where(RIM[:, 0] < 0, 3, 4)
    rim, ids, interior = surface(lambda x, y: 0.10, bodies)
    result = seal_test(rim, ids, interior, lip_height=0.09)
    assert not result.sealed and result.reason == "two_bodies"


def test_45_degree_tilt_does_not_seal():
    rim, ids, interior = surface(lambda x, y: 0.1 + x)  # 45 deg
    assert not seal_test(rim, ids, interior, lip_height=0.0).sealed
    # Even with the rim spread allowed, the tilt rule stops it.
    loose = SealLimits(rim_spread=1.0)
    assert seal_test(rim, ids, interior, 0.0, loose).reason == "tilt"


def test_6mm_bump_inside_the_rim_does_not_seal():
    rim, ids, interior = surface(lambda x, y: 0.10 + (0.006 if math.hypot(x, y) < 1e-9 else 0.0))
    result = seal_test(rim, ids, interior, lip_height=0.09)
    assert not result.sealed and result.reason == "bump"
    rim, ids, interior = surface(lambda x, y: 0.10 + (0.004 if math.hypot(x, y) < 1e-9 else 0.0))
    assert seal_test(rim, ids, interior, lip_height=0.09).sealed


def test_missing_surface_and_reach():
    rim, ids, interior = surface(lambda x, y: 0.10)
    ids = ids.copy()
    ids[3] = -1
    assert seal_test(rim, ids, interior, 0.09).reason == "no_surface"
    rim, ids, interior = surface(lambda x, y: 0.10)
    assert seal_test(rim, ids, interior, lip_height=0.101).reason == "out_of_reach"


@given(a=st.floats(-0.5, 0.5), b=st.floats(-0.5, 0.5), c=st.floats(-1, 1))
@settings(max_examples=100, deadline=None)
def test_plane_fit_recovers_a_plane(a, b, c):
    rim, _, _ = surface(lambda x, y: a * x + b * y + c)
    np.testing.assert_allclose(fit_plane(rim), [a, b, c], atol=1e-9)


@pytest.mark.parametrize("deg, sealed", [(10, True), (25, True), (35, False)])
def test_the_bellows_takes_a_plane_tilted_up_to_the_tilt_limit(deg, sealed):
    slope = math.tan(math.radians(deg))
    rim, ids, interior = surface(lambda x, y: 0.1 + slope * x)
    result = seal_test(rim, ids, interior, lip_height=0.0)
    assert result.sealed is sealed and result.reason == ("sealed" if sealed else "tilt")


def test_a_rim_warped_beyond_the_limit_does_not_seal_even_when_level():
    # A saddle: +-5 mm around the rim, flat on average (10 mm departure from its plane).
    rim, ids, interior = surface(lambda x, y: 0.1 + 0.005 * math.cos(2 * math.atan2(y, x)))
    assert seal_test(rim, ids, interior, lip_height=0.0).reason == "rim_spread"
    rim, ids, interior = surface(lambda x, y: 0.1 + 0.003 * math.cos(2 * math.atan2(y, x)))
    assert seal_test(rim, ids, interior, lip_height=0.0).sealed
