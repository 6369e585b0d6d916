"""`picksim/TotePick-v0`: the pick cell as a gymnasium environment.

One step is one grasp attempt. Every reset rebuilds the simulation from (config, seed),
so nothing leaks between episodes. `info` is deterministic (check_env tests that): the
full `Observation` (grid, ground truth) that policies such as the oracle and the
segmentation harness need, and the wall time of the last attempt's phases, are the
`observation` and `last_timings` attributes of the unwrapped env.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from picksim.bench.episode import PickCell
from picksim.bench.figures import draw_footprint
from picksim.config import SceneConfig
from picksim.robot.cell import CellConfig
from picksim.robot.gripper import CUPS, Grasp
from picksim.robot.picking import PickOutcome, execute
from picksim.sim.bullet import BulletSim
from picksim.sim.observation import Observation
from picksim.sim.scene import Scene

MAX_HEIGHT = 2.0  # metres: bound of the height channel (the cameras hang at 1.2 m)
RENDER_SCALE = 3


class TotePickEnv(gym.Env):
    """Pick polybags from a tote with a 9-cup suction gripper, one grasp per step."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, scene_config: SceneConfig | None = None,
                 cell_config: CellConfig | None = None, double_pick_penalty: float = -5.0,
                 include_cameras: bool = False, render_mode: str | None = None) -> None:
        self.config = scene_config or SceneConfig()
        self.cell_config = cell_config or CellConfig()
        self.double_pick_penalty = double_pick_penalty
        self.include_cameras = include_cameras
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        rows, cols = self.config.grid_shape
        half_l, half_w = self.config.tote_length / 2, self.config.tote_width / 2
        observation = {
            "color": spaces.Box(0, 255, (rows, cols, 3), np.uint8),
            "height": spaces.Box(0.0, MAX_HEIGHT, (rows, cols), np.float32),
        }
        if include_cameras:
            shape = (2, self.config.camera_height_px, self.config.camera_width, 3)
            observation["cameras"] = spaces.Box(0, 255, shape, np.uint8)
        self.observation_space = spaces.Dict(observation)
        self.action_space = spaces.Dict({
            "pose": spaces.Box(np.array([-half_l, -half_w, -math.pi], np.float32),
                               np.array([half_l, half_w, math.pi], np.float32)),
            "cups": spaces.MultiBinary(CUPS),
        })
        self._sim: BulletSim | None = None
        self._cell: PickCell | None = None
        self._observation: Observation | None = None
        self._last: tuple[Grasp, PickOutcome] | None = None
        self._counts: Counter = Counter()
        self._scene_seed = 0
        self._observe_s = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._scene_seed = int(self.np_random.integers(2**31))
        if self._sim is None:
            self._sim = BulletSim(self.config.time_step)
        self._cell = PickCell(self._sim, self.config, self._scene_seed)
        self._counts = Counter()
        self._last = None
        self._observation = self._cell.observe()
        return self._arrays(), self._info(None)

    def step(self, action: dict[str, np.ndarray]
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._cell is None:
            raise RuntimeError("call reset() before step()")
        x, y, yaw = (float(v) for v in np.asarray(action["pose"], dtype=np.float64))
        cups = tuple(bool(c) for c in np.asarray(action["cups"]).reshape(CUPS))
        grasp = Grasp(x=x, y=y, yaw=yaw, cups=cups)
        outcome = execute(self._cell.scene, self._cell.arm, grasp, self.cell_config)
        self._counts[outcome.outcome] += 1
        self._last = (grasp, outcome)
        reward = {"single": 1.0, "double": self.double_pick_penalty, "miss": 0.0}[outcome.outcome]
        terminated = not self._cell.scene.bags
        start = time.perf_counter()
        self._observation = self._cell.observe()
        self._observe_s = time.perf_counter() - start
        return self._arrays(), reward, terminated, False, self._info(outcome)

    def _arrays(self) -> dict[str, np.ndarray]:
        obs = self._observation
        arrays = {"color": obs.color, "height": np.clip(obs.height, 0.0, MAX_HEIGHT)}
        if self.include_cameras:
            arrays["cameras"] = np.stack([c.color for c in obs.cameras])
        return arrays

    @property
    def observation(self) -> Observation:
        """The full observation behind the last arrays returned."""
        return self._observation

    @property
    def scene(self) -> Scene:
        """The live tote (its bags and their plans), for diagnostics."""
        if self._cell is None:
            raise RuntimeError("call reset() first")
        return self._cell.scene

    @property
    def last_timings(self) -> dict[str, float]:
        """Seconds of the last step's phases: the pick's, and observe (render + fuse)."""
        if self._last is None:
            return {}
        return {**self._last[1].timings, "observe": self._observe_s}

    def _info(self, outcome: PickOutcome | None) -> dict[str, Any]:
        record = None
        if outcome is not None:
            record = outcome.to_dict()
            del record["timings"]  # wall time is not deterministic; see last_timings
        info = {"scene_seed": self._scene_seed, "bags_left": len(self._cell.scene.bags),
                "counts": {k: self._counts[k] for k in ("single", "double", "miss")}}
        if record is not None:  # a reset's info has no outcome: a key of one type, for the
            info["outcome"] = record  # vector envs that stack the infos of many envs
        return info

    def render(self) -> np.ndarray | None:
        """The top-down colour view with the last grasp's footprint (green: sealed cup,
        orange: open but not sealed, grey: closed) and its outcome."""
        if self.render_mode != "rgb_array" or self._observation is None:
            return None
        obs = self._observation
        image = cv2.resize(obs.color, None, fx=RENDER_SCALE, fy=RENDER_SCALE,
                           interpolation=cv2.INTER_NEAREST)
        if self._last is not None:
            grasp, outcome = self._last
            draw_footprint(image, obs.grid, grasp, outcome.cups, RENDER_SCALE)
            label = f"{outcome.outcome}: {outcome.sealed_cups} sealed"
            cv2.putText(image, label, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2)
        return image

    def close(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None
        super().close()


class FlatActionWrapper(gym.ActionWrapper):
    """One Box action for RL libraries: (x, y, yaw, 9 cup values; a cup opens above 0.5)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        pose = env.action_space["pose"]
        self.action_space = spaces.Box(np.concatenate([pose.low, np.zeros(CUPS, np.float32)]),
                                       np.concatenate([pose.high, np.ones(CUPS, np.float32)]))

    def action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        action = np.asarray(action, dtype=np.float32)
        return {"pose": action[:3], "cups": (action[3:] > 0.5).astype(np.int8)}
