"""`picksim report`: one self-contained HTML page per set of runs, to look at failures.

The summary table of the runs, then a gallery per run: every double pick, and a seeded
sample of misses and single picks. Each entry is re-simulated (`picksim.bench.replay`) to draw
what the policy saw and did, and says whether the replay ended as recorded.
"""

from __future__ import annotations

import base64
import html
from collections import Counter
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from picksim.bench.replay import attempt_picture, load_run_settings, replay
from picksim.bench.results import cups_text, load_run, rate_text
from picksim.outdir import write_atomic

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 1400px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
td, th { border: 1px solid #bbb; padding: 4px 10px; text-align: right; }
th:first-child, td:first-child { text-align: left; }
.entry { margin: 1.5em 0; } .entry img { max-width: 100%; border: 1px solid #ccc; }
.bad { color: #b00; font-weight: bold; } .legend span { padding: 0 6px; }
"""


def gallery_indices(records: list[dict[str, Any]], sample: int, seed: int = 0
                    ) -> list[int]:
    """Every double pick, plus up to `sample` misses and `sample` singles (seeded), in order."""
    rng = np.random.default_rng(seed)
    chosen = [i for i, r in enumerate(records) if r["outcome"] == "double"]
    for kind in ("miss", "single"):
        pool = [i for i, r in enumerate(records) if r["outcome"] == kind]
        if pool:
            chosen += rng.choice(pool, size=min(sample, len(pool)), replace=False).tolist()
    return sorted(chosen)


def _cup_verdicts(record: dict[str, Any]) -> str:
    """'3 sealed, 6 out_of_reach': the seal-test verdicts of an attempt's open cups."""
    counts = Counter(c["reason"] for c in record["cups"] if c["open"])
    return ", ".join(f"{n} {reason}" for reason, n in counts.most_common()) or "none"


def _png_data(rgb: np.ndarray) -> str:
    ok, buffer = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return "data:image/png;base64," + base64.b64encode(buffer.tobytes()).decode("ascii")


def _summary_table(summaries: list[dict[str, Any]]) -> str:
    head = ("<tr><th>run</th><th>model</th><th>attempts</th><th>double picks</th>"
            "<th>double-pick rate (95 % CI)</th><th>avg sealed cups (95 % CI)</th>"
            "<th>misses</th><th>protocol</th></tr>")
    rows = []
    for folder, s in summaries:
        rows.append(f"<tr><td>{html.escape(str(folder))}</td><td>{html.escape(s['model'])}</td>"
                    f"<td>{s['attempts']}</td><td>{s['double_picks']}</td>"
                    f"<td>{rate_text(s)}</td><td>{cups_text(s)}</td>"
                    f"<td>{s['misses']}</td><td>{html.escape(str(s.get('protocol')))}</td></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


def build_report(folders: list[Path], out: Path, sample: int = 6, progress: bool = True) -> int:
    """Write the HTML report; returns the number of gallery entries."""
    summaries = [(f, load_run(f)[0]) for f in folders]
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>picksim report</title>",
             f"<style>{STYLE}</style></head><body><h1>picksim run report</h1>",
             "<p>Double pick: two or more bags came up in one grasp. Miss: none did. The "
             "rules are in docs/PROTOCOL.md.</p>", _summary_table(summaries),
             "<p class='legend'>Each entry, left to right: the fused top-down colour view "
             "with the gripper's 3 x 3 cups (<span style='color:#28dc3c'>green</span> sealed, "
             "<span style='color:#ff9600'>orange</span> open but not sealed, "
             "<span style='color:#969696'>grey</span> closed); the true bags; the masks the "
             "model predicted (the one the grasp was planned on outlined in magenta); the bags "
             "that came up, in red. The caption says why each open cup did or did not seal: "
             "<i>out_of_reach</i> (the surface under it lay more than the cup and the bag can "
             "give, 18 mm, below the highest surface under the gripper), <i>rim_spread</i> "
             "(uneven or tilted under the rim), <i>two_bodies</i> (the rim straddled two items), "
             "<i>on_tote</i>, <i>bump</i>, <i>tilt</i>. To look at one attempt alone: "
             "<code>picksim replay RUN --attempt N --out DIR</code>.</p>"]
    entries = 0
    jobs = []
    for folder, _ in summaries:
        settings = load_run_settings(folder)
        jobs.append((folder, settings, gallery_indices(settings.records, sample)))
    total = sum(len(j[2]) for j in jobs)
    with tqdm(total=total, unit="attempt", disable=not progress, desc="replaying") as bar:
        for folder, settings, indices in jobs:
            records = settings.records
            doubles = sum(r["outcome"] == "double" for r in records)
            parts.append(f"<h2>{html.escape(str(folder))}</h2><p>{doubles} double picks "
                         f"(all shown), and a sample of misses and single picks.</p>")
            env = settings.env()
            for index in indices:
                replayed = replay(folder, index, env)
                r = replayed.record
                check = ("replay matches the record" if replayed.matches else
                         "<span class='bad'>replay differs: "
                         + html.escape("; ".join(replayed.differences)) + "</span>")
                caption = (f"attempt {index} (episode {r['episode']}, step {r['step']}): "
                           f"<b>{r['outcome']}</b>"
                           + (f", {html.escape(r['failure'])}" if r["failure"] else "")
                           + f"; lifted bags {r['lifted'] or 'none'}; "
                           f"open cups: {_cup_verdicts(r)}; {check}")
                parts.append(f"<div class='entry' data-outcome='{r['outcome']}'><p>{caption}</p>"
                             f"<img alt='attempt {index}' "
                             f"src='{_png_data(attempt_picture(replayed))}'></div>")
                entries += 1
                bar.update()
            env.close()
    parts.append("</body></html>")
    write_atomic(out, "\n".join(parts).encode())
    return entries
