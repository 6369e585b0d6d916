"""The env as RL libraries take it: one image observation and one normalised Box action.

`ImageObservation`: colour and height as one (160, 240, 4) uint8 image, channel last, so
that stable-baselines3's `CnnPolicy` (and `MultiInputPolicy`, inside a Dict) treat it as
an image; the height channel is the height above the tote floor in units of
`HEIGHT_SCALE_M` (1.5 mm), clipped at 255 (0.38 m, above the 0.30 m tote's rim).

`NormalizedAction`: one Box(12) in [-1, 1]: x and y scaled to the tote's inner half-length
and half-width, yaw to [-pi, pi], and 9 cup values, a cup open above 0 (the threshold of a
tanh-squashed policy's middle). Both record their constructor arguments, as gymnasium's
`check_env` asks of wrappers.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from picksim.robot.gripper import CUPS

HEIGHT_SCALE_M = 0.0015  # metres per unit of the height channel: 255 units = 0.3825 m


class ImageObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """{"color", "height"} -> one (rows, cols, 4) uint8 image: R, G, B, height."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        rows, cols = env.observation_space["height"].shape
        self.observation_space = spaces.Box(0, 255, (rows, cols, 4), np.uint8)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        height = np.clip(np.rint(observation["height"] / HEIGHT_SCALE_M), 0, 255)
        return np.concatenate([observation["color"], height.astype(np.uint8)[..., None]],
                              axis=2)


class NormalizedAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Box(12) in [-1, 1] -> the env's {"pose", "cups"}; bad actions name their field."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ActionWrapper.__init__(self, env)
        pose = env.action_space["pose"]
        self._half = np.maximum(np.abs(pose.low), np.abs(pose.high)).astype(np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (3 + CUPS,), np.float32)

    def action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (3 + CUPS,):
            raise ValueError(f"action must have shape ({3 + CUPS},), got {action.shape}")
        for name, part in (("pose", action[:3]), ("cups", action[3:])):
            if not np.isfinite(part).all():
                raise ValueError(f"action's {name} must be finite, got {part.tolist()}")
            if np.abs(part).max() > 1.0:
                raise ValueError(f"action's {name} must lie in [-1, 1], got {part.tolist()}")
        pose = (action[:3] * self._half).astype(np.float32)
        return {"pose": pose, "cups": (action[3:] > 0.0).astype(np.int8)}

    def reverse(self, pose: np.ndarray, cups: np.ndarray) -> np.ndarray:
        """The normalised action of a grasp (pose in metres and radians, cups 0/1): what a
        policy imitating the planner is trained to output."""
        scaled = np.asarray(pose, np.float64) / self._half
        return np.concatenate([scaled, np.where(np.asarray(cups) > 0, 1.0, -1.0)]
                              ).astype(np.float32)


def rl_env(env: gym.Env) -> gym.Env:
    """The env wrapped for an RL library: image observation, normalised action."""
    return NormalizedAction(ImageObservation(env))

