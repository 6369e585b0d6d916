"""The learned grasp policy: `GraspQualityNet` scores every placement from colour and height,
and the policy takes the placement with the most cups expected to open, never a mask.

The expected cups of a placement are the sum of its nine cup probabilities; the plate must
keep off the walls (the planner's own rule, geometry only). Cups above one half open, then
the planner's depth rule trims them: the highest open cup touches first, and a cup whose
surface lies more than `height_band` below it cannot reach (`PlannerConfig.height_band`).
The 16 placements of most expected cups are ranked again by the expected cups of those
that open after the trim: the best by all nine's can straddle a step and keep one cup,
and a lone cup under protocol 2.4's creases mostly leaks (docs/ENV.md, "A learned grasp
policy"). After a miss the tote is unchanged, so placements within one cup pitch of the
grasps that failed since the last pick are skipped, as the planner skips their masks.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import torch

from picksim.bench.env import MAX_HEIGHT, TotePickEnv
from picksim.bench.grasp_labels import PLANNER, STRIDE, placement_yaws, plate_masks
from picksim.bench.grasp_net import GraspQualityNet, image_tensor
from picksim.bench.policy import Avoid, Decision
from picksim.errors import UsageError
from picksim.robot.gripper import CUP_PITCH, CUP_RADIUS, CUPS, Grasp
from picksim.robot.planner import PlannerConfig, pixel_offsets
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import Observation
from picksim.threads import set_torch_threads
from picksim_assets import WEIGHTS_DIR
from segmentation.checkpoint import quiet_load

SHIPPED = WEIGHTS_DIR / "grasp_fcn.pt"
MIN_EXPECTED_CUPS = 1.0  # below this no placement is worth a try: the policy refuses
CANDIDATES = 16  # placements of most expected cups, ranked again by the cups that open


def load_net(path: str | Path) -> GraspQualityNet:
    """A trained net from a checkpoint written by experiments/release/train_grasp_policy.py."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"grasp policy weights not found: {path}")
    try:
        state = quiet_load(path)
        net = GraspQualityNet(**state["config"])
        net.load_state_dict(state["model"])
    except Exception as error:  # a torn or foreign file: name it, never a traceback
        raise UsageError(f"grasp policy weights unreadable: {path} "
                         f"({type(error).__name__})") from None
    return net.eval()


def surface(height: np.ndarray) -> np.ndarray:
    """The height map `depth_trim` reads: median-filtered, so one noisy pixel moves no cup."""
    return cv2.medianBlur(np.ascontiguousarray(height, np.float32), 3)


def depth_trim(smooth: np.ndarray, row: int, col: int, yaw: float, cups: np.ndarray,
               grid: TopDownGrid, band: float) -> np.ndarray:
    """The open cups whose surface (`surface` of the height map) reaches within `band`
    below the highest open cup's."""
    radius = int(round(CUP_RADIUS / grid.pixel_size))
    tops, lows = np.full(CUPS, -np.inf), np.full(CUPS, -np.inf)
    for i, (dr, dc) in enumerate(pixel_offsets(yaw, grid.pixel_size)):
        r, c = row + dr, col + dc
        patch = smooth[max(r - radius, 0):r + radius + 1, max(c - radius, 0):c + radius + 1]
        if patch.size:
            tops[i], lows[i] = patch.max(), patch.min()
    if not cups.any():
        return cups
    anchor = tops[cups].max()
    return cups & (lows >= anchor - band)


class LearnedGraspPolicy:
    """A `picksim.bench.policy.Policy` that reads only the colour and height arrays."""

    def __init__(self, weights: str | Path = SHIPPED, threads: int | None = None,
                 config: PlannerConfig = PLANNER) -> None:
        set_torch_threads(threads)
        self.net, self.config = load_net(weights), config
        self._plates: np.ndarray | None = None

    def scores(self, color: np.ndarray, height: np.ndarray) -> np.ndarray:
        """(yaws, cups, rows / 2, cols / 2) cup probabilities of every placement."""
        with torch.no_grad():
            logits = self.net(image_tensor(color, height)[None])[0]
        return torch.sigmoid(logits).numpy()

    def plan(self, color: np.ndarray, height: np.ndarray, grid: TopDownGrid,
             avoid: list[tuple[float, float]] | tuple[tuple[float, float], ...] = ()
             ) -> Grasp | None:
        """The grasp to try on these images; None (a refusal) when no placement expects a
        cup or the best one opens none. A grasp always opens a cup, so `picksim run`,
        which avoids the places of failed grasps, and the env, which avoids those of failed
        grasps with open cups, play it alike."""
        if self._plates is None:
            self._plates = plate_masks(grid, self.config)
        probs = self.scores(color, height)
        expected = np.where(self._plates, probs.sum(axis=1), -np.inf)
        rows, cols = np.mgrid[0:expected.shape[1], 0:expected.shape[2]] * STRIDE
        x, y = grid.pixel_to_tote(rows, cols)
        for fx, fy in avoid:
            expected[:, np.hypot(x - fx, y - fy) < CUP_PITCH] = -np.inf
        yaws, smooth = placement_yaws(self.config.yaws), surface(height)
        chosen = None
        for flat in np.argsort(-expected, axis=None, kind="stable")[:CANDIDATES]:
            k, r, c = np.unravel_index(int(flat), expected.shape)
            if expected[k, r, c] < MIN_EXPECTED_CUPS:
                break
            yaw = float(yaws[k])
            cups = probs[k, :, r, c] > 0.5
            if self.config.height_band is not None:
                cups = depth_trim(smooth, int(r * STRIDE), int(c * STRIDE), yaw, cups, grid,
                                  self.config.height_band)
            held = float(probs[k, cups, r, c].sum())  # the expected cups of those that open
            if chosen is None or held > chosen[0]:
                chosen = (held, r, c, yaw, cups)
        if chosen is None or not chosen[-1].any():  # none sure enough, or none reaches
            return None
        _, r, c, yaw, cups = chosen
        return Grasp(x=float(x[r, c]), y=float(y[r, c]), yaw=yaw,
                     cups=tuple(bool(v) for v in cups))

    def reset(self, tote_seed: int) -> None:
        pass  # it draws nothing

    def act(self, observation: Observation, avoid: Avoid, env: TotePickEnv) -> Decision:
        """The grasp, the time it took, and no mask diagnostics (there are no masks). It
        reads the height as the env's observation clips it."""
        start = time.perf_counter()
        grasp = self.plan(observation.color, np.clip(observation.height, 0.0, MAX_HEIGHT),
                          observation.grid, avoid)
        return Decision(grasp, {"segment": 0.0, "plan": time.perf_counter() - start})
