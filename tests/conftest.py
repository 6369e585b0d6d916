"""Shared fixtures: small scenes keep the suite fast on two cores."""

from __future__ import annotations

import pytest

from picksim.config import SceneConfig
from picksim.sim.bullet import BulletSim


@pytest.fixture(scope="session")
def small_config() -> SceneConfig:
    return SceneConfig(bags_min=6, bags_max=8)


@pytest.fixture()
def sim(small_config: SceneConfig):
    with BulletSim(small_config.time_step) as s:
        yield s
