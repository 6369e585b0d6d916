"""The env as RL libraries take it: an image observation and a normalised action that pass
gymnasium's check_env without a warning and meet stable-baselines3's rules for an image
and a Box action (written out here, so that the test needs no SB3)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

import picksim  # noqa: F401  (registers the env)
from picksim.bench.env import TotePickEnv
from picksim.bench.wrappers import HEIGHT_SCALE_M, ImageObservation, NormalizedAction, rl_env
from picksim.robot.gripper import CUPS


def sb3_sees_an_image(space: spaces.Space) -> bool:
    """stable-baselines3's is_image_space: a uint8 Box in [0, 255] of (H, W, C) or
    (C, H, W) with 1, 3 or 4 channels; its NatureCNN needs 36 px or more a side."""
    if not isinstance(space, spaces.Box) or space.dtype != np.uint8 or len(space.shape) != 3:
        return False
    if not (np.all(space.low == 0) and np.all(space.high == 255)):
        return False
    channels_first = np.argmin(space.shape) == 0
    c = space.shape[0] if channels_first else space.shape[-1]
    sides = space.shape[1:] if channels_first else space.shape[:2]
    return c in (1, 3, 4) and min(sides) >= 36


def sb3_likes_the_action(space: spaces.Space) -> bool:
    """stable-baselines3's check_env: a Box action symmetric and normalised to [-1, 1]."""
    return (isinstance(space, spaces.Box) and np.all(space.low == -1)
            and np.all(space.high == 1))


def test_the_wrapped_spaces_meet_sb3s_rules(small_config):
    env = rl_env(TotePickEnv(small_config))
    assert sb3_sees_an_image(env.observation_space)
    assert env.observation_space.shape == (160, 240, 4)
    assert sb3_likes_the_action(env.action_space)
    raw = TotePickEnv(small_config)
    assert not sb3_likes_the_action(gym.spaces.flatten_space(raw.action_space))
    env.close()


def test_the_image_holds_the_colour_and_the_height_at_its_scale(small_config):
    env = ImageObservation(TotePickEnv(small_config))
    image, _ = env.reset(seed=2)
    raw = env.unwrapped.observation
    np.testing.assert_array_equal(image[..., :3], raw.color)
    expected = np.clip(np.rint(np.clip(raw.height, 0, None) / HEIGHT_SCALE_M), 0, 255)
    np.testing.assert_array_equal(image[..., 3], expected.astype(np.uint8))
    assert image[..., 3].max() > 5  # bags stand above the floor
    env.close()


def test_a_normalised_action_maps_to_the_tote_and_back(small_config):
    env = NormalizedAction(TotePickEnv(small_config))
    half_l, half_w = small_config.tote_length / 2, small_config.tote_width / 2
    action = env.action(np.array([1.0, -0.5, 0.5] + [0.2, -0.2] * 4 + [0.0], np.float32))
    np.testing.assert_allclose(action["pose"], [half_l, -half_w / 2, np.pi / 2], rtol=1e-6)
    assert action["cups"].tolist() == [1, 0, 1, 0, 1, 0, 1, 0, 0]
    back = env.reverse(action["pose"], action["cups"])
    np.testing.assert_allclose(back[:3], [1.0, -0.5, 0.5], rtol=1e-6)
    assert back[3:].tolist() == [1, -1, 1, -1, 1, -1, 1, -1, -1]


@pytest.mark.parametrize(("action", "field"), [
    (np.full(3 + CUPS, np.nan), "pose must be finite"),
    (np.zeros(5), "shape"),
    (np.array([2.0, 0, 0] + [0] * CUPS), "pose must lie in [-1, 1]"),
    (np.array([0, 0, 0] + [3.0] * CUPS), "cups must lie in [-1, 1]"),
])
def test_a_bad_action_names_its_field(action, field, small_config):
    env = NormalizedAction(TotePickEnv(small_config))
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        env.action(action)


@pytest.mark.slow
def test_gymnasiums_check_env_passes_without_a_warning(small_config):
    env = rl_env(gym.make("picksim/TotePick-v0", scene_config=small_config))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    # The checker says of any wrapped env that it would rather see env.unwrapped: that is
    # about the checker, not the spaces. Nothing else may be said (the raw env's Box
    # action drew "use a symmetric and normalized space").
    said = [str(w.message) for w in caught if "recommend using the raw environment"
            not in str(w.message)]
    assert said == []
    env.close()
