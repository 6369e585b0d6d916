"""The arm: an IRB 1300-like 6-axis robot with the 9-cup suction tool, beside the tote.

The arm is kinematic: joints are set, not driven, and it collides with nothing in the
physics (bags must not be shoved by an arm the benchmark does not model). It is there
for inverse kinematics, reachability, and the check that it does not hit the tote.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from picksim.robot.gripper import CUP_PITCH
from picksim.sim.bullet import BulletSim
from picksim_assets import ARM_URDF


@dataclass(frozen=True)
class ArmConfig:
    """Where the arm stands and how hard IK tries."""

    # Base on a low pedestal beside the tote's -y long side, facing +y. Measured over a
    # 10 x 10 grid of the interior at 3 heights and 4 yaws: from (0, -0.45, 0.25) 200 of
    # 1200 targets near the base were out of A3's +65 deg; from here none is, within 0.5 mm,
    # and only the tool itself (never the forearm) touches a wall, next to the walls.
    base_position: tuple[float, float, float] = (0.0, -0.55, 0.10)
    base_yaw: float = math.pi / 2
    ik_tolerance: float = 0.002  # metres: IK answers further off than this count as unreachable
    ik_rounds: int = 20


class Arm:
    """The robot in one simulation: IK, joint state, and collision checks."""

    def __init__(self, sim: BulletSim, config: ArmConfig = ArmConfig()) -> None:
        c = sim.client
        self.sim, self.config = sim, config
        self.body = c.loadURDF(str(ARM_URDF), basePosition=config.base_position,
                               baseOrientation=c.getQuaternionFromEuler((0, 0, config.base_yaw)),
                               useFixedBase=True)
        names = {c.getJointInfo(self.body, j)[12].decode(): j
                 for j in range(c.getNumJoints(self.body))}
        self.joints = [j for j in range(c.getNumJoints(self.body))
                       if c.getJointInfo(self.body, j)[2] == c.JOINT_REVOLUTE]
        self.tool = names["tool0"]
        info = [c.getJointInfo(self.body, j) for j in self.joints]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        # Rest pose: elbow up, wrist pointing down, the A2/A3/A5 signs of a top-down pick.
        self.rest = np.array([0.0, 0.3, 0.3, 0.0, math.pi / 2 - 0.6, 0.0])
        for link in range(-1, c.getNumJoints(self.body)):
            c.setCollisionFilterGroupMask(self.body, link, 0, 0)
        self.set_joints(self.rest)

    def park(self) -> None:
        """Turn the arm away from the tote, out of both cameras' view, for a picture."""
        self.set_joints(np.array([math.pi, -0.6, 0.3, 0.0, 0.5, 0.0]))

    def set_joints(self, q: np.ndarray) -> None:
        for joint, value in zip(self.joints, q, strict=True):
            self.sim.client.resetJointState(self.body, joint, float(value))

    def joint_positions(self) -> np.ndarray:
        return np.array([s[0] for s in self.sim.client.getJointStates(self.body, self.joints)])

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and 3 x 3 rotation of tool0 (z along the approach axis)."""
        state = self.sim.client.getLinkState(self.body, self.tool, computeForwardKinematics=1)
        rotation = np.array(self.sim.client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rotation

    def solve_top_down(self, position: tuple[float, float, float], yaw: float
                       ) -> np.ndarray | None:
        """Joint angles putting tool0 at `position` pointing straight down, turned by yaw.

        PyBullet's IK is one damped least-squares pass; repeating it from its own answer
        converges to sub-millimetre accuracy. None when no answer within tolerance and
        limits exists (the joints are left at the rest pose then).
        """
        c = self.sim.client
        target = c.getQuaternionFromEuler((math.pi, 0.0, yaw))
        q = self._seed(position, yaw)
        self.set_joints(q)
        for _ in range(self.config.ik_rounds):
            q = np.array(c.calculateInverseKinematics(
                self.body, self.tool, position, target, maxNumIterations=100,
                residualThreshold=1e-6))[: len(self.joints)]
            self.set_joints(q)
            if self._pose_error(position, yaw) < self.config.ik_tolerance / 4:
                break
        ok = (self._pose_error(position, yaw) <= self.config.ik_tolerance
              and np.all(q >= self.lower) and np.all(q <= self.upper))
        if not ok:
            self.set_joints(self.rest)
            return None
        return q

    def _seed(self, position: tuple[float, float, float], yaw: float) -> np.ndarray:
        """A start near the elbow-up answer: A1 faces the target, A6 undoes A1 and the yaw.

        PyBullet's IK is local; started from a fixed rest pose it falls into the wrong
        wrist branch for many yaws, and its null-space limit handling drags it off target.
        """
        base = np.asarray(self.config.base_position)
        a1 = math.atan2(position[1] - base[1], position[0] - base[0]) - self.config.base_yaw
        a6 = math.remainder(a1 + self.config.base_yaw - yaw, 2 * math.pi)
        return np.array([a1, *self.rest[1:5], a6])

    def _pose_error(self, position: tuple[float, float, float], yaw: float) -> float:
        """Position error plus the cups' displacement from a rotation error (metres)."""
        here, rotation = self.tool_pose()
        want = np.array([[math.cos(yaw), math.sin(yaw), 0.0],
                         [math.sin(yaw), -math.cos(yaw), 0.0], [0.0, 0.0, -1.0]]).T
        angle = math.acos(np.clip((np.trace(want.T @ rotation) - 1) / 2, -1.0, 1.0))
        return float(np.linalg.norm(here - np.asarray(position))) + angle * CUP_PITCH

    def touches(self, body: int, margin: float = 0.0) -> bool:
        """Whether any arm link is within `margin` of `body` at the current joints."""
        return bool(self.sim.client.getClosestPoints(self.body, body, margin))
