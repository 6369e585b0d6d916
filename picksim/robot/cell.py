"""The robot cell as one config: the lift, the cups' holding force, the seal limits and the
film's leaks. A named cell is a JSON file of overrides (assets/cells/*.json), as a named
tote is of the scene's; the protocol's cell is the defaults (docs/PROTOCOL.md, "The
cell"). Scenes and observations never depend on it: only what holds does.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

from picksim.config import Overridable
from picksim.errors import UsageError
from picksim.robot.seal import Leaks, SealLimits


@dataclass(frozen=True)
class CellConfig(Overridable):
    """Everything that decides whether a planned grasp holds, besides the scene."""

    KIND: ClassVar[str] = "cell config"

    lift_height: float = 0.30
    lift_speed: float = 0.5  # m/s
    lifted_rise: float = 0.10  # docs/PROTOCOL.md, "Lift": lifted if it rose this much
    # Per sealed cup: a 12 mm cup at about 55 kPa of vacuum holds pi r^2 dP = 25 N.
    cup_force: float = 25.0
    # Share of its thickness a bagged garment gives under the pressing tool, beyond the
    # bellows' 8 mm: folded knits compress by 30-60 % at the few kPa of a pressed plate
    # (Kawabata KES-FB3), a folded stack at the upper end.
    give_share: float = 0.5
    hold_steps: int = 12  # steps at the top before counting, so loose passengers can drop
    resettle_steps: int = 360  # cap on letting the tote settle after a pick
    descent_checks: tuple[float, ...] = (0.0, 0.08, 0.2)  # metres above the grasp: arm checks
    seal: SealLimits = field(default_factory=SealLimits)
    leaks: Leaks = field(default_factory=Leaks)

    def __post_init__(self) -> None:
        for name in ("lift_height", "lift_speed", "lifted_rise", "cup_force"):
            if not getattr(self, name) > 0:
                raise UsageError(f"invalid cell: {name} must be positive, "
                                 f"got {getattr(self, name)}")
        if not 0.0 <= self.give_share <= 1.0:
            raise UsageError(f"invalid cell: give_share must lie in [0, 1], got {self.give_share}")
        if self.hold_steps < 0 or self.resettle_steps < 0:
            raise UsageError("invalid cell: hold_steps and resettle_steps must be non-negative")

    def to_dict(self) -> dict[str, Any]:
        return json_ready(asdict(self))



def json_ready(value: Any) -> Any:
    """Tuples as lists, as JSON stores them, so a stored config compares equal."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return value


# Before protocol 2.4 the crease density was a scene knob: a stored scene of then names it.
SCENE_KEYS_MOVED_TO_CELL = ("film_crease_density",)


def split_stored_scene(scene: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A stored scene config less the keys that moved to the cell, and those keys as the
    cell's leak overrides (empty for a scene stored since)."""
    leaks = {k: scene[k] for k in SCENE_KEYS_MOVED_TO_CELL if k in scene}
    return {k: v for k, v in scene.items() if k not in leaks}, leaks
