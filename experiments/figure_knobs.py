"""README picture: the fused view of one seed with each ambiguity knob at low and high.

    python experiments/figure_knobs.py [--seed 2] [--out runs/knobs.png]

README's docs/img/knobs.png is drawn by `python experiments/figures.py`, stamped with its
protocol.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from picksim.bench.figures import overlay_instances
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.sim.bullet import BulletSim
from picksim.sim.dataset import render_scene

# (knob, low, high): high is always the more ambiguous end.
KNOBS = [
    ("same_sku_share", 0.0, 1.0),
    ("rim_contrast", 1.0, 0.0),
    ("fold_contrast", 0.0, 1.0),
    ("fold_crease", 0.0, 0.9),
    ("packing_tightness", 0.0, 1.0),
    ("whole_layers", 0.0, 1.0),
]
# Packs form only in rows of one product, which the mixed tote seldom has: this knob moves
# from the protocol's tote.
PROTOCOL_KNOBS = [("joined_pair_share", 0.0, 1.0)]
EASY = dict(same_sku_share=0.0, rim_contrast=1.0, fold_contrast=0.0, fold_crease=0.0,
            packing_tightness=0.0, whole_layers=0.0, joined_pair_share=0.0)
HARD = dict(same_sku_share=1.0, rim_contrast=0.0, fold_contrast=1.0, fold_crease=0.9,
            packing_tightness=1.0, whole_layers=1.0, joined_pair_share=1.0)


def knobs_figure(seed: int, out: str | Path) -> None:
    """The knobs' picture of tote `seed`, written to `out`."""
    # One knob moves at a time from the mixed tote (protocol 1.0's defaults), where each
    # knob's effect is visible on its own.
    base = SceneConfig.load(Path(__file__).resolve().parents[1] / "assets/totes/mixed.json")
    protocol = dataclasses.asdict(SceneConfig())
    rows = [(f"{k} = {lo}", f"{k} = {hi}", {k: lo}, {k: hi}) for k, lo, hi in KNOBS]
    rows += [(f"{k} = {lo} (protocol tote)", f"{k} = {hi} (protocol tote)",
              {**protocol, k: lo}, {**protocol, k: hi}) for k, lo, hi in PROTOCOL_KNOBS]
    rows.append(("all knobs easy", "all knobs hard", EASY, HARD))
    fig, axes = plt.subplots(len(rows), 3, figsize=(11, 2.45 * len(rows)),
                             constrained_layout=True)
    with BulletSim(base.time_step) as sim:
        for ax_row, (lo_label, hi_label, lo, hi) in zip(axes, rows, strict=True):
            lo_obs, _ = render_scene(sim, dataclasses.replace(base, **lo), seed)
            hi_obs, _ = render_scene(sim, dataclasses.replace(base, **hi), seed)
            panels = [(lo_obs.color, lo_label), (hi_obs.color, hi_label),
                      (overlay_instances(hi_obs.color, hi_obs.instances),
                       f"{hi_label}: ground truth")]
            for ax, (image, label) in zip(ax_row, panels, strict=True):
                ax.imshow(image)
                ax.set_title(label, fontsize=9)
                ax.set_xticks([])
                ax.set_yticks([])
    fig.suptitle(f"Ambiguity knobs, seed {seed} (fused top-down colour); "
                 "left: low, middle: high", fontsize=10)
    fig.savefig(out, dpi=75, format="png")
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--out", default="runs/knobs.png", help="where to draw it (README's "
                        "copy is made by experiments/figures.py)")
    args = parser.parse_args()
    knobs_figure(args.seed, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    run_script(main, "figure_knobs.py")
