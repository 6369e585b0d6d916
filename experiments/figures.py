"""Every picture in docs/img and every table the documents quote, made anew from the result
files, so that no document shows numbers its results do not hold.

    python experiments/figures.py [--only NAME,NAME] [--report-grasps 40]

Pictures from result files (experiments/results/*.json): the sensitivity sheet. Pictures
rendered here: the protocol's scene, the mixed tote, the ambiguity
knobs and a page of the failure report (from a small MaskRCNN run in runs/figures,
resumable). Each picture is stamped, in view and in its PNG text, with the protocol it
shows and what it was made from; tests/test_figures.py checks the stamps against
`PROTOCOL_VERSION`. The quoted tables (README.md and docs/*.md, each table in one of them)
stand between `<!-- figures.py: NAME -->` and `<!-- /figures.py -->` and are rewritten
from their result files; the same test renders them again and compares. A table whose
result file is of an earlier protocol (results/history) is quoted with that protocol
named, until it is remade; pictures of earlier protocols live in docs/img/history/.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from PIL import Image, ImageDraw, ImageFont
from PIL.PngImagePlugin import PngInfo

from picksim.bench.stats import fisher_greater
from picksim.errors import run_script
from picksim.outdir import write_atomic
from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import RESULTS, ROOT

IMG = ROOT / "docs" / "img"
README = ROOT / "README.md"


def documents() -> list[Path]:
    """The documents that quote tables: README and docs/*.md."""
    return [README, *sorted((ROOT / "docs").glob("*.md"))]
STAMP_KEY = "picksim-protocol"
SOURCE_KEY = "picksim-source"
FOOTER_PX = 22


# ---- stamps ----------------------------------------------------------------------------

def stamp(path: Path, protocol: str, source: str) -> None:
    """Add a footer naming the protocol and the source to a PNG, and the same in its text
    chunks (read back by `read_stamp`)."""
    image = Image.open(path).convert("RGB")
    out = Image.new("RGB", (image.width, image.height + FOOTER_PX), "white")
    out.paste(image, (0, 0))
    draw = ImageDraw.Draw(out)
    draw.text((6, image.height + 4), f"picksim protocol {protocol} - made by python "
              f"experiments/figures.py from {source}", fill=(60, 60, 60),
              font=ImageFont.load_default(size=13))
    info = PngInfo()
    info.add_text(STAMP_KEY, protocol)
    info.add_text(SOURCE_KEY, source)
    write_atomic(path, lambda tmp: out.save(tmp, format="PNG", pnginfo=info))


def read_stamp(path: Path) -> tuple[str | None, str | None]:
    """(protocol, source) a picture was stamped with; (None, None) for an unstamped one."""
    with Image.open(path) as image:
        text = getattr(image, "text", {}) or {}
        return text.get(STAMP_KEY), text.get(SOURCE_KEY)


def result_path(name: str) -> Path:
    """A result file of this protocol, else of an older one (results/history): README
    quotes an older table, labelled with its protocol, until it is remade."""
    for folder in (RESULTS, RESULTS / "history"):
        if (folder / f"{name}.json").is_file():
            return folder / f"{name}.json"
    raise FileNotFoundError(f"{(RESULTS / name).relative_to(ROOT)}.json is missing")


def result(name: str) -> dict[str, Any]:
    return json.loads(result_path(name).read_text())


def result_protocol(doc: dict[str, Any]) -> str | None:
    """The protocol a result file was made under: its own field, or its rows', or else
    the protocol of the commit it names (result files older than the field; None when
    even that cannot be read)."""
    found = {doc.get("protocol")} | {r.get("protocol") for r in doc.get("rows", [])
                                     if isinstance(r, dict)}
    found.discard(None)
    if len(found) > 1:
        raise ValueError(f"a result file of several protocols: {sorted(found)}")
    if found:
        return found.pop()
    return protocol_at(str(doc.get("commit", "")).removesuffix("+dirty"))


def protocol_at(commit: str) -> str | None:
    """PROTOCOL_VERSION as picksim/protocol.py stood at `commit` (None: no such commit)."""
    if not re.fullmatch(r"[0-9a-f]{7,40}", commit):
        return None
    shown = subprocess.run(["git", "show", f"{commit}:picksim/protocol.py"], cwd=ROOT,
                           capture_output=True, text=True)
    found = re.search(r'^PROTOCOL_VERSION = "([^"]+)"', shown.stdout, re.MULTILINE)
    return found[1] if found else None


def _script(name: str):
    """An experiment script as a module (the experiments folder is not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ---- pictures --------------------------------------------------------------------------

def scene_picture(config_file: str | None) -> Callable[[Path], str]:
    """`picksim scene --seed 0 [--config FILE]`, as README shows it."""
    def make(path: Path) -> str:
        from picksim.cli import main

        argv = ["scene", "--seed", "0", "--out", str(path)]
        if main(argv + (["--config", config_file] if config_file else [])) != 0:
            raise RuntimeError(f"picksim {' '.join(argv)} failed")
        return "picksim scene --seed 0" + (f" --config {config_file}" if config_file else "")
    return make


def knobs_picture(path: Path) -> str:
    _script("figure_knobs").knobs_figure(seed=2, out=path)
    return "experiments/figure_knobs.py --seed 2"


def sensitivity_picture(path: Path) -> str:
    from picksim.bench.sensitivity import plot_sheet

    plot_sheet(result("sensitivity")["rows"], path)
    return "experiments/results/sensitivity.json"


def training_curve_picture(path: Path) -> str:
    _script("training_curve").curve_figure(result("training_curve"), path)
    return "experiments/results/training_curve.json"


def report_picture(grasps: int) -> Callable[[Path], str]:
    """The first page of `picksim report` on a small MaskRCNN run: its table line and the
    first gallery entries (every double pick first), drawn as the report draws them."""
    def make(path: Path) -> str:
        from picksim.bench.harness import RunSpec, run
        from picksim.bench.replay import attempt_picture, replay
        from picksim.bench.report import gallery_indices
        from picksim.bench.results import load_run, rate_text

        folder = ROOT / "runs" / "figures" / "report-maskrcnn"
        run(RunSpec(model="maskrcnn", grasps=grasps, seed=0), folder, workers=1)
        summary, records = load_run(folder)
        chosen = sorted(gallery_indices(records, sample=2),
                        key=lambda i: (records[i]["outcome"] != "double", i))[:3]
        pictures = [attempt_picture(replay(folder, i)) for i in chosen]
        figure = Figure(figsize=(11, 0.6 + 2.4 * len(pictures)), layout="constrained")
        axes = np.atleast_1d(figure.subplots(len(pictures), 1))
        for ax, index, picture in zip(axes, chosen, pictures, strict=True):
            r = records[index]
            ax.imshow(picture)
            ax.set_title(f"attempt {index} (episode {r['episode']}, step {r['step']}): "
                         f"{r['outcome']}, lifted {r['lifted'] or 'none'}", fontsize=9,
                         loc="left")
            ax.set_axis_off()
        figure.suptitle(f"picksim report, runs/figures/report-maskrcnn: {summary['attempts']} "
                        f"attempts, double picks {rate_text(summary)}, "
                        f"{summary['misses']} misses", fontsize=10)
        write_atomic(path, lambda tmp: figure.savefig(tmp, dpi=80, format="png"))
        return f"picksim run --model maskrcnn --grasps {grasps} + picksim report"
    return make


def pictures(report_grasps: int) -> dict[str, tuple[str | None, Callable[[Path], str]]]:
    """docs/img file -> (the result file whose protocol it shows, or None for a picture
    rendered under the code's protocol; its maker, which returns the stamp's source)."""
    return {
        "protocol_scene.png": (None, scene_picture(None)),
        "default_scene.png": (None, scene_picture("assets/totes/mixed.json")),
        "knobs.png": (None, knobs_picture),
        "report.png": (None, report_picture(report_grasps)),
        "sensitivity.png": ("sensitivity", sensitivity_picture),
        "training_curve.png": ("training_curve", training_curve_picture),
    }


# ---- README's tables --------------------------------------------------------------------

def _row(doc: dict[str, Any], run: str) -> dict[str, Any]:
    rows = [r for r in doc["rows"] if r.get("run") == run]
    if len(rows) != 1:
        raise ValueError(f"no single row {run!r} in a robot table result")
    return rows[0]


def _pvalue(p: float) -> str:
    return "p < 0.0001" if p < 0.0001 else f"p = {p:.2g}"


# README's headline: the reference form against the MaskRCNN trained alike, every row from
# one result file (the same totes): (what the robot plans on, its run in the file).
MATCHED_ROWS = (
    ("MaskRCNN trained as `latent` is (`--model maskrcnn-matched`)", "maskrcnn-matched"),
    ("the same MaskRCNN, masks eroded 2 px", "maskrcnn-matched-erode2"),
    ("Latent-MaskRCNN as its reference builds it (`--model latent`), 0.9-confidence masks",
     "latent-p0.9"),
)
# The earlier table, in two parts, made before the reference form took the name `latent`:
# its run "latent-p0.9" is the model now named latent-shared (the same file, renamed).
REPRODUCTION_ROWS = (
    ("MaskRCNN (`--model maskrcnn`)", "maskrcnn"),
    ("MaskRCNN, masks eroded 2 px", "maskrcnn-erode2"),
    ("MaskRCNN, masks eroded 3 px", "maskrcnn-erode3"),
)
EXTENSION_ROWS = (
    ("`latent-shared` (control): the reference's injection in a budget form, one quiet conv "
     "for all levels, 1200 steps (shipped as `latent` when this table was made)",
     "latent-p0.9"),
    ("`latent-conv`: the paper's text form, two 3 x 3 convs add z to the features",
     "latent-conv-p0.9"),
    ("`latent-conv-zero` (control): `latent-conv` with its weights on z started at zero",
     "latent-conv-zero-p0.9"),
    ("`latent-coords` (control): `latent` with two coordinate channels beside z",
     "latent-coords-p0.9"),
    ("`latent-placed`: one global z read by place, with a prior that sees where",
     "latent-placed-p0.9"),
    ("`latent-spatial`: a z per 16 px cell, its posterior started on where the bags meet",
     "latent-spatial-p0.9"),
)
ROBOT_TABLE = "robot_table"


def results_file(name: str) -> str:
    return result_path(name).relative_to(ROOT).as_posix()


Parts = tuple[tuple[str | None, tuple[tuple[str, str], ...]], ...]
EARLIER_PARTS: Parts = (("Reproduction (the paper's baselines)", REPRODUCTION_ROWS),
                        ("Extensions and controls (not the paper's method)", EXTENSION_ROWS))


def robot_table(name: str = ROBOT_TABLE, real_cell: bool = True,
                parts: Parts = EARLIER_PARTS, base_run: str = "maskrcnn"
                ) -> Callable[[], tuple[str, set[str]]]:
    """A robot table of README's from one result file (the same totes for every row): its
    parts (a heading, or None for none, and its rows), each model's double picks and cups,
    Fisher's test against the `base_run` row. `real_cell`: the protocol's tote, whose
    base row is set beside the paper's cell; on another tote a row the file lacks is
    left out."""
    def render() -> tuple[str, set[str]]:
        doc = result(name)
        base = _row(doc, base_run)
        present = {r.get("run") for r in doc["rows"]}
        lines = ["| masks the robot plans on | double picks (one-sided Fisher's exact test "
                 "against the first row) | mean sealed cups |", "|---|---|---|"]
        for part, rows in parts:
            if part is not None:
                lines.append(f"| **{part}** | | |")
            for label, run in rows:
                if not real_cell and run not in present:
                    continue
                r = _row(doc, run)
                text = f"{100 * r['dpr']:.2f} % ({r['double_picks']} of {r['attempts']}"
                if run == base_run:
                    text += "; the paper's cell 4.40 %" if real_cell else ""
                else:
                    text += "; " + _pvalue(fisher_greater(base["double_picks"],
                                                          base["attempts"],
                                                          r["double_picks"], r["attempts"]))
                lines.append(f"| {label} | {text}) | {r['mean_sealed_cups']:.2f} |")
        return "\n".join(lines), {results_file(name)}
    return render


def tradeoff_table(name: str, family_label: str) -> Callable[[], tuple[str, set[str]]]:
    """A trade-off's two families side by side: confidence masks by p, erosion by px."""
    def render() -> tuple[str, set[str]]:
        rows = result(name)["rows"]
        latent = [r for r in rows if r["family"] == "latent"]
        eroded = [r for r in rows if r["family"] == "maskrcnn"]
        lines = [f"| {family_label}, confidence masks | double picks | sealed cups | "
                 "MaskRCNN, eroded | double picks | sealed cups |", "|---|---|---|---|---|---|"]

        def cells(points: list[dict[str, Any]], i: int, point: Callable[[str], str]
                  ) -> list[str]:
            if i >= len(points):
                return ["", "", ""]
            r = points[i]
            return [point(r["point"]), f"{r['double_picks']}/{r['attempts']} "
                    f"({100 * r['dpr']:.2f} %)", f"{r['mean_sealed_cups']:.2f}"]

        for i in range(max(len(latent), len(eroded))):
            row = cells(latent, i, lambda p: p.replace("=", " = ")) + cells(eroded, i, str)
            lines.append("| " + " | ".join(row) + " |")
        return "\n".join(lines + ["", tradeoff_claim(latent, eroded)]), {results_file(name)}
    return render


def tradeoff_claim(latent: list[dict[str, Any]], eroded: list[dict[str, Any]]) -> str:
    """The paper's claim at one holding force: p = 0.9 against MaskRCNN eroded 2 px, by a
    one-sided Fisher's exact test (fewer double picks for the latent)."""
    from scipy import stats

    a = next(r for r in latent if r["point"] == "p=0.9")
    b = next(r for r in eroded if r["point"] == "2 px")
    test = stats.fisher_exact([[a["double_picks"], a["attempts"] - a["double_picks"]],
                               [b["double_picks"], b["attempts"] - b["double_picks"]]],
                              alternative="less")
    return (f"p = 0.9 against 2 px of erosion: {a['double_picks']}/{a['attempts']} at "
            f"{a['mean_sealed_cups']:.2f} cups against {b['double_picks']}/{b['attempts']} at "
            f"{b['mean_sealed_cups']:.2f}, one-sided Fisher {_pvalue(float(test.pvalue))}.")


def sensitivity_table() -> tuple[str, set[str]]:
    from picksim.bench.sensitivity import format_sheet

    return format_sheet(result("sensitivity")["rows"]), {results_file("sensitivity")}


BASELINE = "assets/baselines/dpr.json"


def baseline_table() -> tuple[str, set[str]]:
    """The shipped CI baseline: its fixed set and each model's counts on it."""
    doc = json.loads((ROOT / BASELINE).read_text())
    lines = [f"| model (baseline set: seed {doc['set']['seed']}, {doc['set']['grasps']}+ "
             "attempts) | double picks | mean sealed cups |", "|---|---|---|"]
    for name, entry in doc["models"].items():
        lines.append(f"| {name} | {entry['double_picks']} of {entry['attempts']} "
                     f"({100 * entry['double_picks'] / entry['attempts']:.2f} %) | "
                     f"{entry['mean_sealed_cups']:.2f} |")
    return "\n".join(lines), {BASELINE}


def cell_fit_table() -> tuple[str, set[str]]:
    """Each leak's fit to the real cell's cups, and the cell it gives at its adopted value."""
    from picksim.bench.results import cups_text, rate_text

    lines = ["| leak | fitted (95 %) | adopted | MaskRCNN: double picks, sealed cups | oracle: "
             "double picks, misses | every touching pair merged |", "|---|---|---|---|---|---|"]
    sources = set()
    for mechanism, unit, scale in (("crease", "per m", 1.0), ("edge", "mm", 1000.0)):
        doc = result(f"cell_fit_{mechanism}")
        sources.add(results_file(f"cell_fit_{mechanism}"))
        at = {r["run"]: r for r in doc["at_adopted"]}
        lo, hi = doc["fit"]["ci95"]
        oracle = at["oracle"]
        lines.append(
            f"| `{doc['field']}` | {scale * doc['fit']['value']:.3g} [{scale * lo:.3g}, "
            f"{scale * hi:.3g}] {unit} | {scale * doc['adopted']:g} {unit} | "
            f"{rate_text(at['maskrcnn'])}, {cups_text(at['maskrcnn'])} | "
            f"{oracle['double_picks']} of {oracle['attempts']}, "
            f"{100 * oracle['misses'] / oracle['attempts']:.1f} % | "
            f"{rate_text(at['oracle-merge'])} |")
    return "\n".join(lines), sources


def claims_table() -> tuple[str, set[str]]:
    """Each headline conclusion judged in every named cell (experiments/claims.py)."""
    from claims import verdict_table

    doc = result("claims")
    return verdict_table(doc["claims"], list(doc["cells"])), {results_file("claims")}


def policies_table() -> tuple[str, set[str]]:
    """The env's policies on fixed seeds (experiments/policy_table.py)."""
    from policy_table import table

    return table(result("policy_table")["rows"]), {results_file("policy_table")}


TABLES: dict[str, Callable[[], tuple[str, set[str]]]] = {
    "cell_fit": cell_fit_table,
    "claims": claims_table,
    "policy_table": policies_table,
    "robot_table": robot_table(),
    "robot_table_shifted": robot_table("robot_table_shifted", real_cell=False),
    "robot_table_reference": robot_table("robot_table_reference", parts=((None, MATCHED_ROWS),),
                                         base_run="maskrcnn-matched"),
    "robot_table_reference_shifted": robot_table("robot_table_reference_shifted",
                                                 real_cell=False, parts=((None, MATCHED_ROWS),),
                                                 base_run="maskrcnn-matched"),
    "tradeoff": tradeoff_table("tradeoff", "latent-shared"),
    "tradeoff_spatial": tradeoff_table("tradeoff_spatial", "spatial latent"),
    "tradeoff_placed": tradeoff_table("tradeoff_placed", "placed latent"),
    "sensitivity": sensitivity_table,
    "ci_baseline": baseline_table,
}
BLOCK = re.compile(r"<!-- figures\.py: (?P<name>[a-z_]+) -->\n(?P<body>.*?)\n"
                   r"<!-- /figures\.py -->", re.DOTALL)


def table_block(name: str) -> str:
    """A table as README holds it: the table, then which result files it was made from
    and under which protocol."""
    table, sources = TABLES[name]()
    versions = sorted({result_protocol(json.loads((ROOT / s).read_text())) or "unknown"
                       for s in sources})
    files = ", ".join(f"`{s}`" for s in sorted(sources))
    return f"{table}\n\n(protocol {', '.join(versions)}; made by `python experiments/" \
           f"figures.py` from {files})"


def readme_blocks(text: str) -> dict[str, str]:
    """A document's quoted tables by name, as they stand."""
    return {m["name"]: m["body"] for m in BLOCK.finditer(text)}


def rewrite_readme(text: str) -> str:
    def fill(match: re.Match) -> str:
        name = match["name"]
        if name not in TABLES:
            raise ValueError(f"a document names an unknown table {name!r}")
        return f"<!-- figures.py: {name} -->\n{table_block(name)}\n<!-- /figures.py -->"
    return BLOCK.sub(fill, text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", help="comma-separated picture files or table names "
                        "(default: all)")
    parser.add_argument("--report-grasps", type=int, default=40,
                        help="attempts of the MaskRCNN run the report page is drawn from")
    args = parser.parse_args()
    wanted = set(args.only.split(",")) if args.only else None
    for name, (source, make) in pictures(args.report_grasps).items():
        if wanted is not None and name not in wanted:
            continue
        protocol = result_protocol(result(source)) if source else PROTOCOL_VERSION
        if protocol != PROTOCOL_VERSION:
            print(f"figures: skipped {name}: its result file is of protocol {protocol}, this "
                  f"is {PROTOCOL_VERSION}; remake the result first", file=sys.stderr)
            continue
        path = IMG / name
        stamp(path, protocol, make(path))
        print(f"figures: docs/img/{name} (protocol {protocol})", flush=True)
    for document in documents():
        text = document.read_text()
        new = rewrite_readme(text)
        if new != text:
            document.write_text(new)
            print(f"figures: {document.relative_to(ROOT)}'s quoted tables rewritten from "
                  "their result files")
    return 0


if __name__ == "__main__":
    run_script(main, "figures.py")
