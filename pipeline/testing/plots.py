"""Clinician's plots of a fit (thesis Figures 6.4–6.14): predicted curve over the experimental
mean ± 1 SD band for every channel, phase boundaries as dotted lines. PNG or SVG bytes
(matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

import io
from collections.abc import Iterable
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from gaitlab.pipeline.errors import GaitlabError

GROUPS = {
    "joint_centres_mm": "Joint centres (mm)",
    "segment_angles_deg": "Segment angles (°)",
    "moments_Nm": "Joint moments (N·m)",
    "grf_percent_bw": "GRF (% BW)",
}


def _series(doc: dict[str, Any], group: str) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """[(label, predicted (k,), mean (k,), sd (k,))] for one channel group."""
    pred, exp = doc["predicted"][group], doc["experimental"].get(group, {})
    out = []
    if group == "joint_centres_mm":
        for name, e in exp.items():
            for c, col in (("x", 0), ("y", 1)):
                out.append(
                    (
                        f"{name} {c}",
                        np.asarray(pred[name], float)[:, col],
                        np.array([np.nan if r[col] is None else r[col] for r in e["mean"]], float),
                        np.array([r[col] for r in e["sd"]], float),
                    )
                )
    elif group == "grf_percent_bw":
        for side in ("lead", "trail"):
            for c in ("x", "y"):
                e = exp[side][c]
                out.append((f"{side} {c}", np.asarray(pred[side][c], float), _arr(e["mean"]), _arr(e["sd"])))
    else:
        for name, e in exp.items():
            out.append((name, np.asarray(pred[name], float), _arr(e["mean"]), _arr(e["sd"])))
    return out


def _arr(values: Iterable[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def figure(doc: dict[str, Any], group: str) -> Figure:
    """A matplotlib Figure of one channel group of a fit document."""
    if group not in GROUPS:
        raise GaitlabError(f"unknown plot group {group!r}; use one of {', '.join(GROUPS)}")
    series = _series(doc, group)
    t = np.asarray(doc["predicted"]["time_s"], float)
    cols = 4 if len(series) > 8 else 2
    rows = max(1, int(np.ceil(len(series) / cols)))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.2 * rows), squeeze=False, sharex=True)
    bounds = [p["start_s"] for p in doc["phases"][1:]]
    for ax, (label, p, m, s) in zip(axes.ravel(), series, strict=False):
        ax.fill_between(t, m - s, m + s, color="0.85", label="mean ± 1 SD")
        ax.plot(t, m, color="0.4", lw=1, ls=":", label="experimental")
        ax.plot(t, p, color="tab:blue", lw=1.5, label="model")
        for b in bounds:
            ax.axvline(b, color="k", lw=0.6, ls="--")
        ax.set_title(label, fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(series) :]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{GROUPS[group]} — {doc['model']} model, subject {doc['subject_id']}", fontsize=9)
    fig.tight_layout()
    return fig


def render(doc: dict[str, Any], group: str, fmt: str = "png") -> bytes:
    """PNG or SVG bytes of `figure(doc, group)`."""
    if fmt not in ("png", "svg"):
        raise GaitlabError(f"plot format {fmt!r} is not supported; use png or svg")
    fig = figure(doc, group)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110)
    plt.close(fig)
    return buf.getvalue()
