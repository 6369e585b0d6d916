"""Where a variant's code lives on the image: the stride-16 level of a spatial z, and the
grid of 32 px cells that the placed injection, the placed prior and the grid truth path
number row by row. Not part of the paper's model (its z is one code per image)."""

from __future__ import annotations

import math

SPATIAL_LEVEL, SPATIAL_STRIDE = "2", 16  # the level a spatial z lives on: a cell 4 cm across

GRID_STRIDE = 32  # px of a grid truth cell: bags are 50-80 px long, so a cell holds a seam
SIZE_DIVISIBLE = 32  # the transform pads a batch to multiples of this


def grid_shape(image_size: tuple[int, int]) -> tuple[int, int]:
    """Rows and columns of GRID_STRIDE cells on the padded canvas of an image of `image_size`."""
    rows, cols = (-(-n // SIZE_DIVISIBLE) * SIZE_DIVISIBLE // GRID_STRIDE for n in image_size)
    return rows, cols


def oriented(grid: tuple[int, int], shape: tuple[int, int]) -> tuple[int, int]:
    """`grid` or its transpose, whichever lies as maps of `shape` do. Training transposes
    half its batches (segmentation.train.batch_plan), and `grid_truth` numbers the cells
    row by row on the batch's own canvas: a code read on the untransposed grid there puts
    each cell's value in another cell (the placed runs before this was mended read their
    code so in half their batches)."""
    rows, cols = grid
    lies = math.log(shape[0] / shape[1])
    return grid if abs(lies - math.log(rows / cols)) <= abs(lies - math.log(cols / rows)) \
        else (cols, rows)


def grid_cells(image_size: tuple[int, int]) -> int:
    """How many GRID_STRIDE cells the padded canvas of an image of `image_size` holds."""
    rows, cols = grid_shape(image_size)
    return rows * cols

