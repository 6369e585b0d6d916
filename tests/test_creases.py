import math

import numpy as np
import pytest

from picksim.errors import UsageError
from picksim.robot.creases import Creases, draw_creases, leak_probability, under_lip
from picksim.robot.seal import Leaks
from picksim.sim.polybag import BagShape


def sheet(length=2.0, width=2.0):
    return BagShape(length=length, width=width, thickness=0.03, rim_width=0.012,
                    rim_thickness=0.002, folds=(), crease=0.0, segments=1, wrinkles=())


def test_a_lip_lies_across_a_crease_that_comes_within_its_radius():
    one = Creases(starts=np.array([[-0.05, 0.0]]), ends=np.array([[0.05, 0.0]]))
    assert under_lip(one, np.array([0.0, 0.011]), 0.012)
    assert not under_lip(one, np.array([0.0, 0.013]), 0.012)
    assert under_lip(one, np.array([0.06, 0.0]), 0.012)  # 1 cm past its end
    assert not under_lip(one, np.array([0.07, 0.0]), 0.012)
    none = Creases(starts=np.zeros((0, 2)), ends=np.zeros((0, 2)))
    assert not under_lip(none, np.zeros(2), 0.012)


@pytest.mark.parametrize("density", [5.0, 20.0])
def test_the_share_of_lips_on_a_crease_follows_the_kinematic_formula(density):
    rng = np.random.default_rng(0)
    creases = draw_creases(sheet(), density, rng)
    centres = rng.uniform(-0.8, 0.8, (3000, 2))  # away from the edges, where creases thin out
    share = np.mean([under_lip(creases, c, 0.012) for c in centres])
    assert abs(share - leak_probability(density, 0.012)) < 0.04


def test_no_density_no_creases_and_a_negative_one_is_refused():
    assert len(draw_creases(sheet(), 0.0, np.random.default_rng(0)).starts) == 0
    assert leak_probability(0.0, 0.012) == 0.0
    with pytest.raises(UsageError, match="film_crease_density"):
        Leaks(film_crease_density=-1.0)


def test_creases_lie_on_the_bag():
    shape = sheet(0.2, 0.1)
    creases = draw_creases(shape, 50.0, np.random.default_rng(1))
    middle = (creases.starts + creases.ends) / 2
    assert len(middle) > 0
    assert (np.abs(middle[:, 0]) <= 0.1).all() and (np.abs(middle[:, 1]) <= 0.05).all()
    lengths = np.linalg.norm(creases.ends - creases.starts, axis=1)
    assert (lengths >= 0.03 - 1e-9).all() and (lengths <= 0.08 + 1e-9).all()
    assert math.isclose(leak_probability(1e9, 0.012), 1.0)
