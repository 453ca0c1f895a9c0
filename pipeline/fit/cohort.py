"""Cohort reports across subjects' fits (thesis §6.4): Tables 6.1 (mean RMS per subject), 6.2 (mean
RMS per channel across subjects), 6.3 (mean discontinuity per subject), 6.5 (Pearson and Spearman
correlations with p-values between each summary error and height, mass and gait-cycle time;
Eqs 6.10–6.11 via scipy.stats) and the best/worst subject per group (§6.4.3–6.4.4).

Input: a list of `{"fit": gaitlab.fit.v1 dict, "height_m", "mass_kg"}`; the gait-cycle time is
twice the fitted half cycle (the model is symmetric).
"""
from __future__ import annotations

import numpy as np
from scipy import stats

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.report import mean_discontinuities

GROUPS = ("segment_angle_deg", "joint_centre_mm", "moment_Nm", "grf_percent_bw")


def gait_cycle_time_s(fit: dict) -> float:
    t = fit["predicted"]["time_s"]
    return 2.0 * (t[-1] - t[0])


def table_6_1(entries: list[dict]) -> list[dict]:
    return [{"subject_id": e["fit"]["subject_id"], **e["fit"]["summary"]} for e in entries]


def table_6_3(entries: list[dict]) -> list[dict]:
    return [{"subject_id": e["fit"]["subject_id"], **mean_discontinuities(e["fit"]["discontinuities"])}
            for e in entries]


def table_6_2(entries: list[dict]) -> dict:
    """Mean over subjects of every leaf of the `rms` block (same nesting)."""
    def merge(trees):
        first = trees[0]
        if isinstance(first, dict):
            return {k: merge([t[k] for t in trees]) for k in first}
        vals = [float(v) for v in trees if v is not None]
        return float(np.mean(vals)) if vals else None
    return merge([e["fit"]["rms"] for e in entries])


def correlations(entries: list[dict]) -> list[dict]:
    """Table 6.5: per summary group and characteristic, Pearson r, p and Spearman ρ, p."""
    chars = {"height_m": [e["height_m"] for e in entries], "mass_kg": [e["mass_kg"] for e in entries],
             "gait_cycle_s": [gait_cycle_time_s(e["fit"]) for e in entries]}
    rows = []
    for g in GROUPS:
        err = np.array([np.nan if e["fit"]["summary"][g] is None else e["fit"]["summary"][g] for e in entries])
        for name, x in chars.items():
            x = np.asarray(x, float)
            ok = np.isfinite(err) & np.isfinite(x)
            if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(err[ok]) == 0:
                rows.append({"error": g, "characteristic": name, "n": int(ok.sum()), "pearson_r": None,
                             "pearson_p": None, "spearman_rho": None, "spearman_p": None})
                continue
            pr, sr = stats.pearsonr(x[ok], err[ok]), stats.spearmanr(x[ok], err[ok])
            rows.append({"error": g, "characteristic": name, "n": int(ok.sum()),
                         "pearson_r": float(pr[0]), "pearson_p": float(pr[1]),
                         "spearman_rho": float(sr[0]), "spearman_p": float(sr[1])})
    return rows


def best_and_worst(entries: list[dict]) -> dict:
    out = {}
    for g in GROUPS:
        vals = [(e["fit"]["summary"][g], e["fit"]["subject_id"]) for e in entries if e["fit"]["summary"][g] is not None]
        out[g] = {"best": min(vals)[1], "worst": max(vals)[1]} if vals else {"best": None, "worst": None}
    return out


def cohort_report(entries: list[dict]) -> dict:
    if not entries:
        raise GaitlabError("a cohort report needs at least one subject's fit")
    return {"schema": "gaitlab.cohort.v1", "n_subjects": len(entries),
            "table_6_1": table_6_1(entries), "table_6_2": table_6_2(entries), "table_6_3": table_6_3(entries),
            "table_6_5": correlations(entries), "best_worst": best_and_worst(entries),
            "thesis_means": {"table_6_1": {"segment_angle_deg": 2.64, "joint_centre_mm": 17.36,
                                           "moment_Nm": 16.09, "grf_percent_bw": 3.13},
                             "table_6_3": {"segment_angle_deg": 3.27, "joint_centre_mm": 16.57,
                                           "moment_Nm": 39.86, "grf_percent_bw": 5.25}}}
