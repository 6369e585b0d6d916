"""Tables (laid out like the paper's Tables II and III) and plots of an evaluation folder,
drawn from its metrics.json alone."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from segmentation.evaluate import ordered_rows  # noqa: E402

LABELLED_P = ("0.1", "0.5", "0.9", "1")  # the p sweep's points named in the plot


def _pct(value: float | None) -> str:
    return "-" if value is None or math.isnan(value) else f"{100 * value:.1f}"


def tables(doc: dict[str, Any]) -> str:
    """Markdown: Table II (MR@HP with IoP, AR with IoG, mAP), Table III (ROC AUC), and the
    simulated double-pick rate with the pickable area."""
    lines = [f"Data: {doc['data']}, split {doc['split']}; masks as the robot gets them "
             "(MaskRCNN: score >= 0.5; latent: from K samples, merged by its sample rule). "
             "Figures in %.", "",
             "Table II", "", "| Method | MR@HP (IoP) | AR (IoG) | mAP (IoU) |", "|---|---|---|---|"]
    for label, row in ordered_rows(doc):
        name = label + (f" (p={row['p']:g})" if "p" in row else "")
        lines.append(f"| {name} | {_pct(row['MR_HP'])} | {_pct(row['AR'])} | {_pct(row['AP'])} |")
    lines += ["", "Table III", "", "| Method | ROC AUC (IoU >= 0.5) |", "|---|---|"]
    for label, row in ordered_rows(doc):
        lines.append(f"| {label} | {_pct(row['roc_auc'])} |")
    lines += ["", "Simulated double picks (circles of a cup's radius)", "",
              "| Method | circle DPR | pickable area | IoP 5 % quantile | predictions |",
              "|---|---|---|---|---|"]
    for label, row in ordered_rows(doc):
        lines.append(f"| {label} | {_pct(row['circle_dpr'])} | {row['pickable_area']:.3f} | "
                     f"{row['iop_quantiles']['0.05']:.3f} | {row['predictions']} |")
    samples = doc["curves"].get("latent:samples")
    if samples:
        ged = (f"; generalized energy distance to the ground truth {samples['mean_ged']:.3f}"
               if "mean_ged" in samples else "")
        lines += ["", f"Latent samples (K = {samples['K']}): mean pairwise instance-set distance "
                  f"{samples['mean_sample_diversity']:.3f}, std of the instance count "
                  f"{samples['count_std']:.2f} (0 and 0: the samples agree, the latent is unused)"
                  f"{ged}."]
    lines += ["", "Time", "", "| Model | images | model s | post-processing s | metrics s |",
              "|---|---|---|---|---|"]
    for model, t in doc["timing"].items():
        lines.append(f"| {model} | {t['images']} | {t['model_s']:.1f} | "
                     f"{t.get('postprocess_s', 0.0):.1f} | {t['metrics_s']:.1f} |")
    return "\n".join(lines) + "\n"


def _save(fig: plt.Figure, ax: plt.Axes, path: Path, xlabel: str, ylabel: str) -> Path:
    """The finish every plot shares: labels, grid, legend, written at 120 dpi, closed."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def dpr_plot(doc: dict[str, Any], out: Path) -> Path:
    """dpr_vs_area.png: confidence masks over p, MaskRCNN and its erosion baseline, the
    prior mean, Union-NMS and the oracle."""
    curves, rows = doc["curves"], doc["rows"]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    if "latent:confidence" in curves:
        levels = sorted(curves["latent:confidence"], key=float)
        pts = [curves["latent:confidence"][k] for k in levels]
        ax.plot([p["pickable_area"] for p in pts], [100 * p["circle_dpr"] for p in pts], "o-",
                color="tab:blue", label="Latent confidence masks")
        for k, p in zip(levels, pts, strict=True):
            if k not in LABELLED_P:
                continue
            ax.annotate(f"p={k}", (p["pickable_area"], 100 * p["circle_dpr"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
    if "maskrcnn:erosion" in curves:
        eroded = curves["maskrcnn:erosion"]
        keys = sorted(eroded, key=int)
        ax.plot([eroded[k]["pickable_area"] for k in keys],
                [100 * eroded[k]["circle_dpr"] for k in keys], "s--", color="tab:orange",
                label=f"MaskRCNN eroded {keys[0]}-{keys[-1]} px")
    points = (("MaskRCNN", "*", "tab:red"), ("Latent Prior Mean", "D", "tab:green"),
              ("Latent Union NMS", "^", "tab:purple"), ("Oracle", "P", "black"))
    for label, marker, color in points:
        if label in rows:
            ax.plot(rows[label]["pickable_area"], 100 * rows[label]["circle_dpr"], marker,
                    color=color, markersize=10, label=label)
    return _save(fig, ax, out / "dpr_vs_area.png",
                 "pickable area (predicted / ground-truth area)", "simulated double-pick rate (%)")


def iop_plot(doc: dict[str, Any], out: Path) -> Path | None:
    """iop_quantiles.png: IoP quantiles of the confidence masks over p (latent only)."""
    sweep = doc["curves"].get("latent:confidence")
    if not sweep:
        return None
    levels = sorted(sweep, key=float)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for q in sweep[levels[0]]["iop_quantiles"]:
        ax.plot([float(k) for k in levels], [sweep[k]["iop_quantiles"][q] for k in levels],
                "o-", label=f"{100 * float(q):g} % quantile")
    ax.set_ylim(0, 1.02)
    return _save(fig, ax, out / "iop_quantiles.png", "confidence level p",
                 "IoP with the best ground truth")


def calibration_plot(doc: dict[str, Any], out: Path) -> Path:
    """score_vs_iou.png: each prediction's score against its IoU with the best ground truth,
    binned by score, per method (a calibrated score follows the diagonal's trend)."""
    fig, ax = plt.subplots(figsize=(6, 4.2))
    bins = np.linspace(0, 1, 11)
    for label, row in ordered_rows(doc):
        pairs = np.array(json.loads((out / row["calibration_file"]).read_text())).reshape(-1, 2)
        if not len(pairs):
            continue
        which = np.clip(np.digitize(pairs[:, 0], bins) - 1, 0, len(bins) - 2)
        centres, means = [], []
        for b in range(len(bins) - 1):
            if (which == b).sum() >= 5:
                centres.append(pairs[which == b, 0].mean())
                means.append(pairs[which == b, 1].mean())
        ax.plot(centres, means, "o-", label=f"{label} (AUC {_pct(row['roc_auc'])})")
    ax.plot([0, 1], [0, 1], ":", color="grey")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    return _save(fig, ax, out / "score_vs_iou.png", "prediction score",
                 "mean IoU with the best ground truth")


def write_report(doc: dict[str, Any], out: Path) -> tuple[str, list[Path]]:
    """OUT/tables.md and every plot, redrawn from the metrics document."""
    text = tables(doc)
    (out / "tables.md").write_text(text)
    figures = [dpr_plot(doc, out), iop_plot(doc, out), calibration_plot(doc, out)]
    return text, [f for f in figures if f is not None]
