"""How often an end-to-end seam in the packed rows is a joined pack's seal, against
`joined_pair_share`: the figure the protocol's value of the knob was chosen by.

    python experiments/seal_share.py [--seeds 200] [--shares 0.3,0.4,0.5,0.6,0.7,1.0]
        [--scope pair|tote] [--name seal_share]

From tote plans alone (no physics): per seed, the packed slots that have a neighbour along
their bags' length are the end-to-end seams, and the packs `join_pairs` makes of them the
seals. `--scope tote` decides the packs once per tote (`joined_pair_scope`), where a
two-pack tote still has gaps between its packs. Writes experiments/results/<name>.{json,md}.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from picksim.config import JOINED_PAIR_SCOPES, SceneConfig
from picksim.errors import run_script
from picksim.provenance import provenance, write_result
from picksim.sim.scene import join_pairs, layout_slots, next_along_length, sample_contents


def seams_and_seals(config: SceneConfig, seed: int) -> tuple[int, int]:
    """End-to-end seams of one tote's packed rows, and how many became seals."""
    rng = np.random.default_rng(seed)
    _, plans = sample_contents(config, rng)
    slots = layout_slots(config, plans, rng)
    cells = {slot.cell for slot in slots if slot.cell is not None}
    seams = sum(next_along_length(slot.cell, slot.turned) in cells
                for slot in slots if slot.cell is not None)
    joined, _ = join_pairs(config, plans, slots, rng)
    return seams, sum(bool(p.shape.compartments) for p in joined)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=200)
    parser.add_argument("--shares", default="0.3,0.4,0.5,0.6,0.7,1.0")
    parser.add_argument("--scope", choices=JOINED_PAIR_SCOPES, default="pair")
    parser.add_argument("--name", default="seal_share")
    args = parser.parse_args()
    rows = []
    for share in (float(v) for v in args.shares.split(",")):
        config = dataclasses.replace(SceneConfig(), joined_pair_share=share,
                                     joined_pair_scope=args.scope)
        counts = [seams_and_seals(config, seed) for seed in range(args.seeds)]
        seams, seals = (sum(c[i] for c in counts) for i in (0, 1))
        rows.append({"joined_pair_share": share, "end_to_end_seams": seams, "seals": seals,
                     "seal_share": seals / seams if seams else float("nan")})
    result = {**provenance(), "seeds": args.seeds, "joined_pair_scope": args.scope,
              "rows": rows}
    md = ["# End-to-end seams that are a joined pack's seal", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); tote plans "
          f"of seeds 0-{args.seeds - 1}, packs decided per {args.scope}, protocol tote "
          "otherwise.", "",
          "| joined_pair_share | end-to-end seams | seals | share |", "|---|---|---|---|"]
    md += [f"| {r['joined_pair_share']:g} | {r['end_to_end_seams']} | {r['seals']} | "
           f"{100 * r['seal_share']:.1f} % |" for r in rows]
    write_result(args.name, result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "seal_share.py")
