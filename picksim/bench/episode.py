"""A pick cell: one tote scene, its two cameras and the arm, in one simulation."""

from __future__ import annotations

from picksim.config import SceneConfig
from picksim.robot.arm import Arm, ArmConfig
from picksim.sim.bullet import BulletSim
from picksim.sim.observation import Observation, Viewer
from picksim.sim.scene import Scene, build_scene


class PickCell:
    """A tote built from (config, seed), two cameras and the arm."""

    def __init__(self, sim: BulletSim, config: SceneConfig, seed: int,
                 arm_config: ArmConfig | None = None) -> None:
        self.scene: Scene = build_scene(sim, config, seed)
        self.arm = Arm(sim, arm_config or ArmConfig())
        self.viewer = Viewer.from_config(config)
        self.noise = self.scene.noise_rng()

    def observe(self) -> Observation:
        """Park the arm out of view, render both cameras, fuse."""
        self.arm.park()
        return self.viewer.observe(self.scene, self.noise)
