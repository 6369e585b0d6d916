import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import picksim  # noqa: F401  (registers the env)
from picksim.bench.env import FlatActionWrapper, TotePickEnv
from picksim.robot.gripper import CUPS

CENTRE_ALL = {"pose": np.zeros(3, np.float32), "cups": np.ones(CUPS, np.int8)}


@pytest.mark.slow
def test_check_env_passes(small_config):
    env = gym.make("picksim/TotePick-v0", scene_config=small_config)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_reset_rebuilds_the_same_tote_from_the_same_seed(small_config):
    env = TotePickEnv(small_config)
    first, info = env.reset(seed=5)
    env.step(CENTRE_ALL)
    again, info_again = env.reset(seed=5)  # after a pick changed the tote
    np.testing.assert_array_equal(first["color"], again["color"])
    np.testing.assert_array_equal(first["height"], again["height"])
    assert info == info_again
    other, _ = env.reset(seed=6)
    assert not np.array_equal(first["color"], other["color"])
    env.close()


def test_a_scripted_policy_over_a_few_steps(small_config):
    env = gym.make("picksim/TotePick-v0", scene_config=small_config, render_mode="rgb_array")
    obs, info = env.reset(seed=1)
    assert obs["color"].shape == (160, 240, 3) and obs["height"].dtype == np.float32
    outcomes = []
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(CENTRE_ALL)
        outcomes.append(info["outcome"]["outcome"])
        assert reward == {"single": 1.0, "double": -5.0, "miss": 0.0}[outcomes[-1]]
        if terminated:
            break
    assert info["counts"] == {k: outcomes.count(k) for k in ("single", "double", "miss")}
    frame = env.render()
    assert frame.shape == (480, 720, 3) and frame.dtype == np.uint8
    env.close()


def test_flat_action_wrapper(small_config):
    env = FlatActionWrapper(TotePickEnv(small_config))
    assert env.action_space.shape == (12,)
    action = env.action(np.array([0.1, -0.1, 0.5] + [0.9, 0.1] * 4 + [0.6], np.float32))
    np.testing.assert_allclose(action["pose"], [0.1, -0.1, 0.5])
    assert action["cups"].tolist() == [1, 0, 1, 0, 1, 0, 1, 0, 1]


@pytest.mark.slow
def test_async_vector_env_has_one_client_per_worker(small_config):
    envs = gym.vector.AsyncVectorEnv(
        [lambda: gym.make("picksim/TotePick-v0", scene_config=small_config) for _ in range(2)])
    obs, _ = envs.reset(seed=[3, 3])
    np.testing.assert_array_equal(obs["color"][0], obs["color"][1])
    actions = {"pose": np.zeros((2, 3), np.float32), "cups": np.ones((2, 9), np.int8)}
    _, rewards, _, _, _ = envs.step(actions)
    assert rewards[0] == rewards[1]
    envs.close()


def test_importing_the_env_leaves_a_users_plotting_backend_alone():
    import subprocess
    import sys

    code = ("import sys, gymnasium as gym, picksim; gym.make('picksim/TotePick-v0'); "
            "print('matplotlib.pyplot' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"


def test_a_vector_env_stacks_the_infos_across_an_autoreset(small_config):
    """A reset's info has no outcome key and a step's has one, of one type: the stacked
    infos of a vector env survive the reset that follows a truncation."""
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make("picksim/TotePick-v0", scene_config=small_config,
                          max_episode_steps=1) for _ in range(2)])
    _, info = envs.reset(seed=[4, 5])
    assert "outcome" not in info
    actions = {"pose": np.zeros((2, 3), np.float32), "cups": np.ones((2, 9), np.int8)}
    for _ in range(3):  # truncated at every step: each next step is an autoreset
        _, _, _, truncated, info = envs.step(actions)
    assert "counts" in info
    envs.close()


def test_a_leaky_cell_changes_what_holds_never_what_the_cameras_see(small_config):
    """The same tote under the tightest and the leakiest cell: the same observation, the
    same bags; the leaky cell seals fewer cups on the same grasp (its leaks are drawn on
    their own streams, after the seal geometry)."""
    from picksim.robot.cell import CellConfig
    from picksim.robot.seal import EDGE_LEAK_MAX, Leaks
    tight = gym.make("picksim/TotePick-v0", scene_config=small_config,
                     cell_config=CellConfig.load("assets/cells/no_leak.json"))
    leaky = gym.make("picksim/TotePick-v0", scene_config=small_config, cell_config=CellConfig(
        leaks=Leaks(film_crease_density=20.0, edge_leak_length=EDGE_LEAK_MAX)))
    seen = [env.reset(seed=3) for env in (tight, leaky)]
    for key in ("color", "height"):
        np.testing.assert_array_equal(seen[0][0][key], seen[1][0][key])
    assert seen[0][1] == seen[1][1]
    plans = [[b.plan for b in env.unwrapped.scene.bags] for env in (tight, leaky)]
    assert plans[0] == plans[1]
    steps = [env.step(CENTRE_ALL)[4]["outcome"] for env in (tight, leaky)]
    assert steps[1]["sealed_cups"] < steps[0]["sealed_cups"]
    assert {"crease", "edge"} & {c["reason"] for c in steps[1]["cups"]}
    for env in (tight, leaky):
        env.close()
