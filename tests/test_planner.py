import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.config import SceneConfig
from picksim.robot.gripper import cup_offsets
from picksim.robot.planner import GraspPlanner, PlannerConfig, best_placement, pixel_offsets
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import Observation
from segmentation.metrics import disc
from segmentation.prediction import Prediction

GRID = TopDownGrid.from_config(SceneConfig())
BAG_TOP = 0.03  # metres above the floor: a mask's surface at a bag's height


def flat() -> np.ndarray:
    return np.full((GRID.rows, GRID.cols), BAG_TOP)


def observation(height: np.ndarray) -> Observation:
    shape = (GRID.rows, GRID.cols)
    return Observation(color=np.zeros((*shape, 3), np.uint8), height=height.astype(np.float32),
                       instances=np.zeros(shape, np.int32), observed=np.ones(shape, bool),
                       cameras=(), grid=GRID)


def masks(*boxes):
    out = np.zeros((len(boxes), GRID.rows, GRID.cols), bool)
    for k, (r0, r1, c0, c1) in enumerate(boxes):
        out[k, r0:r1, c0:c1] = True
    return out


def test_offsets_form_the_3x3_grid():
    offsets = pixel_offsets(0.0, GRID.pixel_size)
    assert sorted(map(tuple, offsets)) == sorted((r, c) for r in (-16, 0, 16) for c in (-16, 0, 16))
    assert disc(4.8).sum() == 69


def test_large_square_mask_opens_all_nine_cups_at_its_centre():
    m = masks((50, 110, 90, 150))  # 60 x 60 px = 150 mm square
    grasp = GraspPlanner().plan(observation(flat()),
                                Prediction(masks=m, scores=np.ones(1)))
    assert grasp.open_cups == 9 and grasp.yaw == 0.0
    x, y = GRID.pixel_to_tote(np.array(79.5), np.array(119.5))
    assert abs(grasp.x - x) <= 0.0025 and abs(grasp.y - y) <= 0.0025


def test_narrow_mask_opens_one_row_turned_along_it():
    m = masks((70, 82, 60, 180))  # 12 px tall, 120 px long: one row of cups along x
    grasp = GraspPlanner().plan(observation(flat()),
                                Prediction(masks=m, scores=np.ones(1)))
    assert grasp.open_cups == 3
    assert grasp.yaw == 0.0
    rows_used = {k % 3 for k, is_open in enumerate(grasp.cups) if is_open}
    assert len(rows_used) == 1  # cups 3 i + j with one j: a single row along the mask


def test_top_most_mask_wins_even_with_fewer_cups():
    m = masks((10, 70, 20, 80), (90, 102, 100, 200))
    height = flat()
    height[90:102, 100:200] += 0.2  # the narrow mask is 20 cm higher
    grasp = GraspPlanner().plan(observation(height), Prediction(masks=m, scores=np.ones(2)))
    assert grasp.mask == 1 and grasp.open_cups == 3


def test_within_tolerance_the_most_cups_win_and_avoid_skips_a_mask():
    m = masks((10, 70, 20, 80), (90, 102, 100, 200))
    height = flat()
    height[90:102, 100:200] += 0.02
    planner = GraspPlanner()
    grasp = planner.plan(observation(height), Prediction(masks=m, scores=np.ones(2)))
    assert grasp.mask == 0 and grasp.open_cups == 9
    again = planner.plan(observation(height), Prediction(masks=m, scores=np.ones(2)),
                         avoid=((grasp.x, grasp.y),))
    assert again.mask == 1


def test_plate_stays_off_the_walls_and_erosion_shrinks():
    m = masks((0, 60, 0, 60))  # a square in the tote's corner
    grasp = GraspPlanner().plan(observation(flat()),
                                Prediction(masks=m, scores=np.ones(1)))
    half = 0.06 * (abs(math.cos(grasp.yaw)) + abs(math.sin(grasp.yaw)))
    assert grasp.x - half >= -0.3 and grasp.y + half <= 0.2
    small = masks((50, 96, 90, 136))  # 46 px: nine cups fit only without erosion
    plain = GraspPlanner().plan(observation(flat()),
                                Prediction(masks=small, scores=np.ones(1)))
    eroded = GraspPlanner(PlannerConfig(erode_px=3)).plan(
        observation(flat()), Prediction(masks=small, scores=np.ones(1)))
    assert plain.open_cups == 9 and eroded.open_cups < 9


def test_no_mask_no_grasp():
    empty = Prediction.empty((GRID.rows, GRID.cols))
    assert GraspPlanner().plan(observation(flat()), empty) is None


def test_cups_open_on_one_side_of_a_step_deeper_than_the_band():
    m = masks((50, 110, 90, 150))  # 60 x 60 px: nine cups fit
    height = flat()
    height[:, 120:] += 0.03  # the right half of the mask 30 mm higher (a bag on a bag)
    obs = observation(height)
    grasp = GraspPlanner().plan(obs, Prediction(masks=m, scores=np.ones(1)))
    rows, cols = GRID.tote_to_pixel(*(np.array([grasp.x, grasp.y]) + cup_offsets(grasp.yaw)).T)
    opened = [height[r, c] for r, c, o in zip(rows, cols, grasp.cups, strict=True) if o]
    assert len(opened) == 6 and len(set(opened)) == 1  # two columns, all on one side
    blind = GraspPlanner(PlannerConfig(height_band=None)).plan(
        obs, Prediction(masks=m, scores=np.ones(1)))
    assert blind.open_cups == 9


def test_a_mask_of_bare_floor_is_not_an_item():
    m = masks((10, 70, 20, 80), (90, 130, 100, 140))  # the floor's mask holds more cups
    height = np.zeros((GRID.rows, GRID.cols))
    height[90:130, 100:140] = 0.012  # a thin bag, within the top-most tolerance of the floor
    grasp = GraspPlanner().plan(observation(height), Prediction(masks=m, scores=np.ones(2)))
    assert grasp.mask == 1
    floor_only = Prediction(masks=m[:1], scores=np.ones(1))
    assert GraspPlanner().plan(observation(height), floor_only) is None


def exhaustive_choice(obs, prediction):
    """The planner's rule searched over every mask: the top-most masks with a placement
    (within the tolerance of the highest), then the most cups, the higher, the first."""
    config = PlannerConfig()
    found = []
    for index, mask in enumerate(prediction.masks):
        height = float(np.median(obs.height[mask]))
        placement = best_placement(mask, GRID, config, obs.height)
        if height >= config.min_item_height and placement is not None:
            found.append((index, height, placement[0]))
    if not found:
        return None
    top = max(h for _, h, _ in found)
    return max((f for f in found if f[1] >= top - config.height_tolerance),
               key=lambda f: (f[2], f[1], -f[0]))[0]


def test_a_top_mask_no_cup_fits_on_leaves_the_top_to_the_next():
    m = masks((10, 70, 20, 80), (90, 96, 100, 200))  # a 6 px sliver: no cup disc fits
    height = flat()
    height[90:96, 100:200] += 0.2
    grasp = GraspPlanner().plan(observation(height), Prediction(masks=m, scores=np.ones(2)))
    assert grasp.mask == 0 and grasp.open_cups == 9


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 120), st.integers(4, 60), st.integers(0, 180),
                          st.integers(4, 70), st.floats(0.0, 0.12)), min_size=1, max_size=5))
def test_searching_only_the_top_masks_chooses_what_a_search_of_all_would(items):
    height = np.zeros((GRID.rows, GRID.cols))
    boxes = []
    for r0, h, c0, w, top in items:  # later boxes lie on earlier ones
        height[r0:r0 + h, c0:c0 + w] = top
        boxes.append((r0, r0 + h, c0, c0 + w))
    prediction = Prediction(masks=masks(*boxes), scores=np.ones(len(boxes)))
    grasp = GraspPlanner().plan(observation(height), prediction)
    expected = exhaustive_choice(observation(height), prediction)
    assert (grasp is None and expected is None) or grasp.mask == expected
