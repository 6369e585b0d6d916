"""The COCO-format tote data sets that `picksim generate` writes, as torch samples.

Only files are read: colour PNG, 16-bit height PNG (metres per unit in the data set's
`info.height_scale_m`) and RLE masks. Nothing here imports picksim.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from pycocotools import mask as mask_utils

from segmentation.maskrcnn import image_tensor


class DataError(ValueError):
    """A data set that cannot be read, with a one-line reason."""


class ToteDataset(torch.utils.data.Dataset):
    """Images and Mask R-CNN targets of one split, optionally flipped and transposed.

    Transposing, then flipping horizontally and/or vertically, reaches all eight symmetries
    of the rectangle's grid (the 90-degree rotations among them); a transposed tote is
    160 px wide and 240 px tall.
    """

    def __init__(self, root: str | Path, split: str) -> None:
        self.root = Path(root)
        path = self.root / "annotations" / f"{split}.json"
        try:
            coco = json.loads(path.read_text())
        except OSError:
            raise DataError(f"no annotations for split {split!r}: {path} is missing") from None
        except json.JSONDecodeError:
            raise DataError(f"{path} is not valid JSON") from None
        try:
            self.info: dict[str, Any] = coco["info"]  # how the data set was made
            self.scale = float(coco["info"]["height_scale_m"])
            self.pixel_size = float(coco["info"]["pixel_size_m"])
            self.images = sorted(coco["images"], key=lambda im: im["id"])
            self.annotations: dict[int, list[dict[str, Any]]] = {}
            for ann in coco["annotations"]:
                self.annotations.setdefault(ann["image_id"], []).append(ann)
        except (KeyError, TypeError):
            raise DataError(f"{path} is not a picksim COCO data set (info, images, "
                            "annotations)") from None
        if not self.images:
            raise DataError(f"{path} holds no images")

    def __len__(self) -> int:
        return len(self.images)

    def _read(self, name: str, flags: int) -> np.ndarray:
        image = cv2.imread(str(self.root / "images" / name), flags)
        if image is None:
            raise DataError(f"cannot read image {self.root / 'images' / name}")
        return image

    def truth_masks(self, index: int) -> np.ndarray:
        """(N, H, W) uint8 ground-truth masks of image `index`, empty ones dropped, read from
        the annotations alone (no image is decoded)."""
        info = self.images[index]
        anns = self.annotations.get(info["id"], [])
        if not anns:
            return np.zeros((0, info["height"], info["width"]), np.uint8)
        masks = np.stack([mask_utils.decode(a["segmentation"]) for a in anns])
        return masks[masks.reshape(len(masks), -1).any(axis=1)]

    def arrays(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Image `index` as the robot observes it: (H, W, 3) uint8 colour, (H, W) float32
        height in metres."""
        info = self.images[index]
        color = cv2.cvtColor(self._read(info["file_name"], cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        height = self._read(info["height_file"], cv2.IMREAD_UNCHANGED).astype(np.float32)
        return np.ascontiguousarray(color), height * np.float32(self.scale)

    def load(self, index: int, flips: tuple[bool, bool] = (False, False),
             transpose: bool = False) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        color, height = self.arrays(index)
        masks = self.truth_masks(index)
        if transpose:
            color, height = color.transpose(1, 0, 2), height.T
            masks = masks.transpose(0, 2, 1)
        for axis, flip in ((1, flips[0]), (0, flips[1])):
            if flip:
                color, height = np.flip(color, axis), np.flip(height, axis)
                masks = np.flip(masks, axis + 1)
        masks = np.ascontiguousarray(masks)
        boxes = []
        for m in masks:
            rows, cols = np.nonzero(m)
            boxes.append([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1])
        image = image_tensor(color, height)
        target = {"boxes": torch.tensor(boxes, dtype=torch.float32).reshape(-1, 4),
                  "labels": torch.ones(len(masks), dtype=torch.int64),
                  "masks": torch.from_numpy(masks)}
        return image, target

    def __getitem__(self, index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        return self.load(index)
