"""Every shipped checkpoint predicts what it predicted when its prediction was recorded
(tests/data/shipped_predictions.json): a refactor of the models must not move a mask.

    python tests/test_shipped_predictions.py --write   # record anew, on purpose only

Each file predicts on the protocol's tote of seed 0: MaskRCNN once, a latent its prior
mean and its 0.9-confidence masks of 4 samples (seed 0).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

RECORD = Path(__file__).parent / "data" / "shipped_predictions.json"


def observation():
    from picksim.config import SceneConfig
    from picksim.sim.bullet import BulletSim
    from picksim.sim.dataset import render_scene

    config = SceneConfig()
    with BulletSim(config.time_step) as sim:
        return render_scene(sim, config, 0)[0]


def summary(prediction) -> dict:
    """What is compared: each mask's area and its score, in order."""
    return {"areas": [int(m.sum()) for m in prediction.masks],
            "scores": [round(float(s), 4) for s in prediction.scores]}


def predictions() -> dict[str, dict]:
    from picksim.bench.registry import WEIGHTS_DIR
    from picksim.threads import set_torch_threads
    from segmentation.checkpoint import load, read
    from segmentation.segmenter import LatentSegmenter, MaskRCNNSegmenter

    set_torch_threads(1)
    obs = observation()
    out = {}
    from picksim.bench.learned_policy import SHIPPED as GRASP_NET

    for path in sorted(p for p in WEIGHTS_DIR.glob("*.pt") if p != GRASP_NET):
        kind = read(path)["kind"]
        model = load(path, kind)[0]
        if kind == "maskrcnn":
            out[path.name] = {"mean": summary(MaskRCNNSegmenter(model).predict(obs))}
        else:
            out[path.name] = {
                "mean": summary(LatentSegmenter(model, "mean").predict(obs)),
                "confidence": summary(LatentSegmenter(model, "confidence", 0.9, 4, seed=0)
                                      .predict(obs))}
    return out


@pytest.mark.slow
def test_every_shipped_file_predicts_as_recorded():
    recorded = json.loads(RECORD.read_text())
    now = predictions()
    assert set(now) == set(recorded)
    for name, modes in recorded.items():
        for mode, want in modes.items():
            got = now[name][mode]
            assert got["areas"] == want["areas"], (name, mode)
            np.testing.assert_allclose(got["scores"], want["scores"], atol=2e-4,
                                       err_msg=f"{name} {mode}")


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    RECORD.write_text(json.dumps(predictions(), indent=1) + "\n")
    print(f"wrote {RECORD}")
