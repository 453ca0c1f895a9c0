"""Cohort reports across subjects' fits (thesis §6.4): Tables 6.1 (mean RMS per subject), 6.2 (mean
RMS per channel across subjects), 6.3 (mean discontinuity per subject), 6.5 (Pearson and Spearman
correlations with p-values between each summary error and height, mass and gait-cycle time;
Eqs 6.10–6.11 via scipy.stats) and the best/worst subject per group (§6.4.3–6.4.4).

Input: `CohortEntry(fit: FitDocument, height_m, mass_kg)` per subject; the gait-cycle time is
twice the fitted half cycle (the model is symmetric). Output: a JSON-ready `gaitlab.cohort.v1` dict.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from gaitlab.pipeline.documents.fit import FitDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.report import mean_discontinuities

GROUPS = ("segment_angle_deg", "joint_centre_mm", "moment_Nm", "grf_percent_bw")
CHARACTERISTICS = ("height_m", "mass_kg", "gait_cycle_s")
THESIS_MEANS = {
    "table_6_1": {
        "segment_angle_deg": 2.64,
        "joint_centre_mm": 17.36,
        "moment_Nm": 16.09,
        "grf_percent_bw": 3.13,
    },
    "table_6_3": {
        "segment_angle_deg": 3.27,
        "joint_centre_mm": 16.57,
        "moment_Nm": 39.86,
        "grf_percent_bw": 5.25,
    },
}


@dataclass(frozen=True)
class CohortEntry:
    """One subject of a cohort: its fit and the characteristics Table 6.5 correlates with."""

    fit: FitDocument
    height_m: float
    mass_kg: float

    @property
    def subject_id(self) -> str:
        return self.fit.subject_id

    def characteristic(self, name: str) -> float:
        return gait_cycle_time_s(self.fit) if name == "gait_cycle_s" else float(getattr(self, name))

    def error(self, group: str) -> float | None:
        return getattr(self.fit.summary, group)


def gait_cycle_time_s(fit: FitDocument) -> float:
    t = fit.predicted.time_s
    return 2.0 * (t[-1] - t[0])


def table_6_1(entries: Sequence[CohortEntry]) -> list[dict]:
    return [{"subject_id": e.subject_id, **e.fit.summary.model_dump(include=set(GROUPS))} for e in entries]


def table_6_3(entries: Sequence[CohortEntry]) -> list[dict]:
    return [{"subject_id": e.subject_id, **mean_discontinuities(e.fit.discontinuities)} for e in entries]


def table_6_2(entries: Sequence[CohortEntry]) -> dict:
    """Mean over subjects of every leaf of the `rms` block (same nesting)."""

    def merge(trees):
        first = trees[0]
        if isinstance(first, dict):
            return {k: merge([t[k] for t in trees]) for k in first}
        vals = [float(v) for v in trees if v is not None]
        return float(np.mean(vals)) if vals else None

    return merge([e.fit.rms for e in entries])


def means(rows: list[dict]) -> dict:
    """The cohort mean of each group of a Table 6.1 / 6.3 (subjects with a value)."""
    out = {}
    for g in GROUPS:
        vals = [r[g] for r in rows if r.get(g) is not None]
        out[g] = float(np.mean(vals)) if vals else None
    return out


def correlation(x: Sequence[float], err: Sequence[float | None]) -> dict:
    """Pearson r, p and Spearman ρ, p of the finite pairs (None where fewer than 3 or no spread)."""
    xa = np.asarray(x, float)
    ea = np.array([np.nan if v is None else v for v in err], float)
    ok = np.isfinite(xa) & np.isfinite(ea)
    row: dict = {
        "n": int(ok.sum()),
        "pearson_r": None,
        "pearson_p": None,
        "spearman_rho": None,
        "spearman_p": None,
    }
    if ok.sum() < 3 or np.ptp(xa[ok]) == 0 or np.ptp(ea[ok]) == 0:
        return row
    pr, sr = stats.pearsonr(xa[ok], ea[ok]), stats.spearmanr(xa[ok], ea[ok])
    row.update(
        pearson_r=float(pr[0]), pearson_p=float(pr[1]), spearman_rho=float(sr[0]), spearman_p=float(sr[1])
    )
    return row


def correlations(entries: Sequence[CohortEntry]) -> list[dict]:
    """Table 6.5: per summary group and characteristic, Pearson r, p and Spearman ρ, p."""
    return [
        {
            "error": g,
            "characteristic": c,
            **correlation([e.characteristic(c) for e in entries], [e.error(g) for e in entries]),
        }
        for g in GROUPS
        for c in CHARACTERISTICS
    ]


def scatter(entries: Sequence[CohortEntry]) -> dict:
    """Figures 6.15–6.17's points: per characteristic, per group, [(subject, x, error)]."""
    return {
        c: {
            g: [{"subject_id": e.subject_id, "x": e.characteristic(c), "error": e.error(g)} for e in entries]
            for g in GROUPS
        }
        for c in CHARACTERISTICS
    }


def best_and_worst(entries: Sequence[CohortEntry]) -> dict:
    out = {}
    for g in GROUPS:
        vals = [(v, e.subject_id) for e in entries if (v := e.error(g)) is not None]
        out[g] = {"best": min(vals)[1], "worst": max(vals)[1]} if vals else {"best": None, "worst": None}
    return out


def moments_tracked(entries: Sequence[CohortEntry]) -> list[str]:
    """The subjects whose fit pulled its moment nodes toward the trial's own inverse dynamics
    (`moment_prior.id_ridge_applied`): for them the moment column is weakly tracked, not an
    independent prediction as in the thesis (§4.5.3 tracked kinematics only)."""
    return [e.subject_id for e in entries if (e.fit.moment_prior or {}).get("id_ridge_applied")]


def cohort_report(entries: Sequence[CohortEntry]) -> dict:
    if not entries:
        raise GaitlabError("a cohort report needs at least one subject's fit")
    t61, t63 = table_6_1(entries), table_6_3(entries)
    return {
        "schema": "gaitlab.cohort.v1",
        "n_subjects": len(entries),
        "table_6_1": t61,
        "table_6_1_means": means(t61),
        "table_6_2": table_6_2(entries),
        "table_6_3": t63,
        "table_6_3_means": means(t63),
        "table_6_5": correlations(entries),
        "figures_6_15_6_17": scatter(entries),
        "best_worst": best_and_worst(entries),
        "thesis_means": THESIS_MEANS,
        "moments_tracked": moments_tracked(entries),
    }
