"""The clinical curves and the spatio-temporal table as CSV (one row per % of the gait cycle).

    curves_csv(clinical, normal=None) -> str
        percent, then per side and channel: <side>_<channel>_mean, _sd, _n_cycles,
        then (with a normal set) normal_<channel>_mean, normal_<channel>_sd
    table_csv(clinical) -> str
        parameter, left_mean, left_sd, left_n, right_mean, right_sd, right_n

Empty cells where a value is unknown (no SD with one cycle, no kinetics without a plate). Plain
RFC 4180 CSV with a header row, "." decimals, no comment lines, so spreadsheets and pandas read
it as it is.
"""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np

from gaitlab.pipeline.documents.clinical import CHANNELS, ClinicalDoc
from gaitlab.pipeline.normative.sets import NormativeSet

SIDES = ("left", "right")


def _cell(value: object) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return ""
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def curves_csv(clinical: ClinicalDoc, normal: NormativeSet | None = None) -> str:
    """Every curve of both sides, one row per % cycle (module docstring)."""
    percent = np.asarray(clinical.percent, dtype=float)
    columns: list[tuple[str, list[Any]]] = [("percent", percent.tolist())]
    for side in SIDES:
        curves = clinical.sides[side].curves
        for channel in CHANNELS:
            curve = curves.get(channel)
            if curve is None:
                continue
            sd = curve.sd if curve.sd is not None else [None] * len(percent)
            columns += [
                (f"{side}_{channel}_mean", curve.mean),
                (f"{side}_{channel}_sd", sd),
                (f"{side}_{channel}_n_cycles", [curve.n_cycles] * len(percent)),
            ]
    if normal is not None:
        for channel in CHANNELS:
            if channel in normal.bands:
                band_mean, band_sd = normal.bands[channel].at(percent)
                columns.append((f"normal_{channel}_mean", band_mean.tolist()))
                columns.append(
                    (f"normal_{channel}_sd", [None] * len(percent) if band_sd is None else band_sd.tolist())
                )
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([name for name, _ in columns])
    for i in range(len(percent)):
        writer.writerow([_cell(values[i]) for _, values in columns])
    return out.getvalue()


def table_csv(clinical: ClinicalDoc) -> str:
    """The spatio-temporal table, one row per parameter (module docstring)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["parameter"] + [f"{side}_{what}" for side in SIDES for what in ("mean", "sd", "n")])
    names = list(clinical.sides["left"].spatio_temporal)
    for name in names:
        row = [name]
        for side in SIDES:
            stat = clinical.sides[side].spatio_temporal.get(name)
            row += [_cell(stat.mean), _cell(stat.sd), str(stat.n)] if stat else ["", "", "0"]
        writer.writerow(row)
    return out.getvalue()
