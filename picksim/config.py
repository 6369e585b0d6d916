"""Scene configuration: every knob of the tote generator, with the calibrated defaults.

The defaults are the protocol's (docs/PROTOCOL.md, "The tote"; docs/SCENES.md, "The
ambiguity knobs"). A change to one of them needs a measured reason, written next to the field.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

from picksim.errors import UsageError

JOINED_PAIR_SCOPES = ("pair", "tote")  # where a joined pack is decided (SceneConfig)


class Overridable:
    """A config dataclass read from (a subset of) its fields, or a JSON file of them, as a
    named tote or cell is; unknown keys are an error naming `KIND` ("scene config")."""

    KIND: ClassVar[str]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        return from_overrides(cls, data, cls.KIND)

    @classmethod
    def load(cls, path: str | Path) -> Self:
        return load_overrides(cls, path, cls.KIND)


@dataclass(frozen=True)
class SceneConfig(Overridable):
    """Everything a tote scene follows from, besides the seed."""

    KIND: ClassVar[str] = "scene config"

    # Tote (inner dimensions, metres). The tote frame has its origin at the centre of
    # the inner floor, x along the long side, y along the short side, z up.
    tote_length: float = 0.60
    tote_width: float = 0.40
    tote_depth: float = 0.30
    tote_wall: float = 0.01

    # Polybags.
    bags_min: int = 6
    bags_max: int = 20
    # One product per tote, its size drawn from these ranges: apparel that ships in bags
    # up to about 9 x 12 in (underwear, socks, kids' wear, folded tops). A bag's size
    # against the 10.4 cm footprint decides how many cups can land on it and whether a
    # grasp on a merged mask straddles the seam (docs/PROTOCOL.md, "What changed from 2.1
    # to 2.2"); the cell's film leaks are the cell's (picksim.robot.cell).
    bag_length_range: tuple[float, float] = (0.12, 0.24)
    bag_width_range: tuple[float, float] = (0.08, 0.17)
    bag_thickness_range: tuple[float, float] = (0.015, 0.050)
    bag_mass_range: tuple[float, float] = (0.1, 0.8)
    rim_width: float = 0.012  # flat sealed rim around every bag
    rim_thickness: float = 0.002  # total thickness of the welded rim
    wrinkle_amplitude: float = 0.002  # metres, on the puffy part of the top surface
    segmented_share: float = 0.35  # share of bags built of 2-3 hinged rigid segments
    hinge_friction: float = 0.05  # N m, the damper on each hinge
    hinge_limit_deg: float = 80.0
    friction: float = 0.6  # plastic on plastic

    # Ambiguity knobs (docs/SCENES.md, "The ambiguity knobs"). The defaults are the protocol's
    # tote (docs/PROTOCOL.md, "The tote"): one product, laid flat in flush rows and whole
    # layers, faint rims, folds as bright as rims: a replenishment tote of apparel, and
    # the case where a model must tell two flush bags of one look apart. On the mixed tote
    # (assets/totes/mixed.json) merged masks mostly spill from a top bag onto a lower
    # one, a height step no grasp lifts across.
    same_sku_share: float = 1.0  # share of bags of the main product; each other bag is unique
    rim_contrast: float = 0.1  # 0: the rim looks like the bag; 1: a bright, clear rim
    fold_contrast: float = 1.0  # 0: folds invisible; 1: folds as bright as a rim
    fold_crease: float = 0.5  # depth of a fold's crease as a share of the bag's thickness
    packing_tightness: float = 1.0  # 0: random drop; 1: aligned rows laid flush
    # Share of totes filled with whole layers of the main product (the count moved to the
    # nearest whole layers within bags_min..bags_max): a tote filled from a case pack holds
    # complete layers, so picking starts on a full flush top layer (docs/PROTOCOL.md, "The
    # tote").
    whole_layers: float = 1.0
    # Chance that a bag of the main product in a packed row is joined to its neighbour
    # along its length: two bags welded at a shared seal and hinged there (a two-pack in
    # one film, or bags left joined at their perforation). One item to pick, whose seal
    # looks as the seam between two flush bags does: the same look carrying either truth,
    # so a model cannot decide it from the image and must be unsure there. An ambiguity
    # knob, not a physical calibration: chosen so a seam along a row is about as often a
    # seal as a gap (docs/PROTOCOL.md, "What changed from 2.2 to 2.3").
    joined_pair_share: float = 0.6
    # Where the join is decided. "pair" (the protocol): every end-to-end pair on its own, so
    # seals and gaps are mixed in one tote and which seam is which is a coin flip per seam.
    # "tote": one draw per tote, with chance `joined_pair_share`, decides whether the main
    # product comes as two-packs (a product property: a SKU is sold as a two-pack or not);
    # then every packed bag is joined to its free neighbour along its length. The
    # ambiguity is then one question per tote, the kind one image-wide z can carry (the
    # paper's model; assets/totes/two_pack_totes.json, docs/HISTORY.md "One z per tote").
    joined_pair_scope: str = "pair"
    label_probability: float = 0.3  # share of products with a printed label
    color_noise: float = 3.0  # std of colour noise, 0-255 units, per camera pixel
    depth_noise: float = 0.001  # std of depth noise in metres, per camera pixel

    # Cameras: two, looking straight down from above the tote centre line.
    camera_height: float = 1.2  # above the tote floor
    camera_offset: float = 0.12  # each camera sits this far from the centre along x
    camera_width: int = 320
    camera_height_px: int = 240
    camera_fov_deg: float = 30.0  # vertical field of view
    camera_near: float = 0.5
    camera_far: float = 2.0

    # Observation: top-down grid over the tote interior.
    pixel_size: float = 0.0025  # metres per pixel -> 240 x 160 px

    # Physics.
    # 1/120 s: settles a tote in ~110 steps of ~1.8 ms (1/240 s took ~300 steps, same escapes).
    time_step: float = 1.0 / 120.0
    settle_max_steps: int = 1500
    settle_check_every: int = 20
    settle_linear_speed: float = 0.01  # m/s: a body slower than this has settled
    settle_angular_speed: float = 0.2  # rad/s
    max_resamples: int = 10  # a scene that fails this many times in a row is an error

    def __post_init__(self) -> None:
        checks = [
            (0 < self.bags_min <= self.bags_max, "need 0 < bags_min <= bags_max"),
            (self.pixel_size > 0, "pixel_size must be positive"),
        ]
        for name in ("same_sku_share", "rim_contrast", "fold_contrast", "fold_crease",
                     "packing_tightness", "whole_layers", "joined_pair_share", "label_probability",
                     "segmented_share"):
            value = getattr(self, name)
            checks.append((0.0 <= value <= 1.0, f"{name} must lie in [0, 1], got {value}"))
        checks.append((self.joined_pair_scope in JOINED_PAIR_SCOPES,
                       f"joined_pair_scope must be one of {JOINED_PAIR_SCOPES}, "
                       f"got {self.joined_pair_scope!r}"))
        for name in ("bag_length_range", "bag_width_range", "bag_thickness_range",
                     "bag_mass_range"):
            lo, hi = getattr(self, name)
            checks.append((0 < lo <= hi, f"{name} must be 0 < low <= high, got {(lo, hi)}"))
        checks.append((self.bag_width_range[1] < self.tote_width
                       and self.bag_length_range[1] < self.tote_length,
                       "bags must fit in the tote"))
        for ok, message in checks:
            if not ok:
                raise UsageError(f"invalid scene config: {message}")

    @property
    def grid_shape(self) -> tuple[int, int]:
        """Observation size (rows, cols): rows run along y, columns along x."""
        return (round(self.tote_width / self.pixel_size), round(self.tote_length / self.pixel_size))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)



def _field_default(field: dataclasses.Field) -> Any:
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return field.default


def from_overrides(cls: type, data: dict[str, Any], what: str) -> Any:
    """A frozen config dataclass from (a subset of) its fields, typed as its defaults are;
    a nested config takes a dict of its own overrides. Unknown keys and values of the
    wrong kind are usage errors naming the key (`what`: e.g. "scene config")."""
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise UsageError(f"unknown {what} keys: {', '.join(unknown)}")
    values = {}
    for key, value in data.items():
        default = _field_default(known[key])
        if dataclasses.is_dataclass(default):
            if not isinstance(value, dict):
                raise UsageError(f"{what} key {key} needs an object of overrides")
            value = from_overrides(type(default), value, f"{what} {key}")
        elif isinstance(default, tuple):
            if not isinstance(value, list | tuple) or (default and len(value) != len(default)):
                raise UsageError(f"{what} key {key} needs {len(default)} numbers")
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
                raise UsageError(f"{what} key {key} needs numbers, got {value!r}")
            value = tuple(float(v) for v in value)
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise UsageError(f"{what} key {key} needs a string, got {value!r}")
        elif isinstance(default, bool) or not isinstance(value, int | float) \
                or isinstance(value, bool):
            raise UsageError(f"{what} key {key} needs a number, got {value!r}")
        elif isinstance(default, int):
            if value != int(value):
                raise UsageError(f"{what} key {key} needs an integer, got {value}")
            value = int(value)
        else:
            value = float(value)
        values[key] = value
    return cls(**values)


def load_overrides(cls: type, path: str | Path, what: str) -> Any:
    """`from_overrides` of a JSON file; every failure is one usage error naming the file."""
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError:
        raise UsageError(f"{what} {path} is not a text (JSON) file") from None
    except OSError as exc:
        raise UsageError(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{what} {path} is not valid JSON: {exc.msg}") from None
    if not isinstance(data, dict):
        raise UsageError(f"{what} {path} must hold a JSON object")
    try:
        return from_overrides(cls, data, what)
    except UsageError as exc:  # name the file the bad key came from
        raise UsageError(f"{path}: {exc}") from None
