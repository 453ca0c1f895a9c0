"""Test data for the page tests: a database with subjects, processed real trials and fits.

`make_app(data_dir)` builds the service's app (gaitlab.app.api.main.create_app) when it exists, else a bare
FastAPI app holding the same state (settings, db) with only the pages mounted. `fit_like(trial)` makes
a document with the shape of gaitlab.fit.v1 from a processed trial (the trial's own curves as the
experimental mean, a smooth offset as the "prediction"), so the pages can be tested before and
independently of the fit pipeline; its rms/discontinuities are computed from its own arrays.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

import numpy as np

from gaitlab.app.api.main import create_app
from gaitlab.app.core.config import load_settings
from gaitlab.app.core.security import create_token
from gaitlab.app.db.engine import Database
from gaitlab.app.db.migrate import upgrade_to_head
from gaitlab.app.db.models import Fit, Role, Subject, Trial, TrialState

REPO = Path(__file__).resolve().parents[2]


def make_app(data_dir: Path):
    settings = load_settings(environ={"GAITLAB_DATA_DIR": str(data_dir)}, dotenv=None)
    return create_app(settings)


def database(app) -> Database:
    return app.state.db


def ensure_schema(app) -> None:
    """The service's own migrations (as `gaitlab serve` does)."""
    upgrade_to_head(app.state.settings.url)


def tokens(app) -> dict[str, str]:
    """One token secret per role."""
    out = {}
    with app.state.db.write() as session:
        for role in Role:
            _, out[role.value] = create_token(session, role, f"test {role.value}")
    return out


@cache
def processed(name: str, static: str | None = None) -> dict:
    """A real trial through the real pipeline (cached per session)."""
    from gaitlab.pipeline.process import process_trial
    from tests.conftest import real_trial_path

    static_path = real_trial_path(static) if static else None
    return process_trial(real_trial_path(name), static_path=static_path).model_dump(mode="json")


def _xy(points) -> np.ndarray:
    """[[x, y] | None per frame] → (k, 2) with NaN for missing frames."""
    return np.array([[np.nan, np.nan] if p is None else p for p in points], float)


def _nan_list(values) -> list:
    return [None if not np.all(np.isfinite(v)) else (v.tolist() if np.ndim(v) else float(v)) for v in values]


def _rms(a, b) -> float | None:
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(np.sqrt(np.nanmean(d**2))) if np.isfinite(d).any() else None


def fit_like(trial: dict, offset: float = 1.0) -> dict:
    """A fit.v1-shaped document from a processed trial (see module docstring); NOT a model fit."""
    sag, cycle = trial["sagittal"], trial["cycle"]
    t = np.asarray(sag["time_s"], float)  # contract: s from the file's first frame
    wave = offset * np.sin(np.pi * (t - t[0]) / (t[-1] - t[0]))
    predicted = {"time_s": t.tolist(), "joint_centres_mm": {}, "segment_angles_deg": {}, "grf_percent_bw": {}}
    experimental = {"joint_centres_mm": {}, "segment_angles_deg": {}, "grf_percent_bw": {}}
    for name, points in sag["joint_centres_mm"].items():
        xy = _xy(points)
        predicted["joint_centres_mm"][name] = _nan_list(xy + 5 * wave[:, None])
        experimental["joint_centres_mm"][name] = {"mean": _nan_list(xy), "sd": np.full_like(xy, 4.0).tolist()}
    for name, values in sag["segment_angles_deg"].items():
        v = np.asarray(values, float)
        predicted["segment_angles_deg"][name] = (v + 2 * wave).tolist()
        experimental["segment_angles_deg"][name] = {"mean": v.tolist(), "sd": np.full_like(v, 3.0).tolist()}
    for side in ("lead", "trail"):
        predicted["grf_percent_bw"][side], experimental["grf_percent_bw"][side] = {}, {}
        for axis in ("x", "y"):
            v = np.asarray(sag["grf_percent_bw"][side][axis], float)
            predicted["grf_percent_bw"][side][axis] = (v + 3 * wave).tolist()
            experimental["grf_percent_bw"][side][axis] = {
                "mean": v.tolist(),
                "sd": np.full_like(v, 5.0).tolist(),
            }
    angle_rms = {
        seg: {
            "lead_stance": _rms(
                predicted["segment_angles_deg"][f"lead_{seg}"],
                experimental["segment_angles_deg"][f"lead_{seg}"]["mean"],
            ),
            "trail_swing": _rms(
                predicted["segment_angles_deg"][f"trail_{seg}"],
                experimental["segment_angles_deg"][f"trail_{seg}"]["mean"],
            ),
        }
        for seg in ("foot", "tibia", "femur")
    }
    angle_rms["hat"] = {
        "lead_stance": None,
        "trail_swing": _rms(
            predicted["segment_angles_deg"]["hat"], experimental["segment_angles_deg"]["hat"]["mean"]
        ),
    }

    def centre(name, axis):
        return _rms(
            _xy(predicted["joint_centres_mm"][name])[:, axis],
            _xy(experimental["joint_centres_mm"][name]["mean"])[:, axis],
        )

    jc = {
        j: {
            "lead_stance": {a: centre(f"lead_{j}", i) for i, a in enumerate("xy")},
            "trail_swing": {a: centre(f"trail_{j}", i) for i, a in enumerate("xy")},
        }
        for j in ("met", "ankle", "knee")
    }
    jc["hip"] = {
        limb: {a: centre("hip", i) for i, a in enumerate("xy")} for limb in ("lead_stance", "trail_swing")
    }
    jc["hat"] = {
        "lead_stance": {"x": None, "y": None},
        "trail_swing": {a: centre("hat_cm", i) for i, a in enumerate("xy")},
    }
    grf = {
        a: {
            "lead_stance": _rms(
                predicted["grf_percent_bw"]["lead"][a], experimental["grf_percent_bw"]["lead"][a]["mean"]
            ),
            "trail_swing": _rms(
                predicted["grf_percent_bw"]["trail"][a], experimental["grf_percent_bw"]["trail"][a]["mean"]
            ),
        }
        for a in ("x", "y")
    }
    rng = np.random.default_rng(0)
    disc = {
        "events": ["TO1", "FC1", "TO2", "FC2"],
        "joint_centres_mm": {
            j: {a: rng.uniform(0, 20, 4).round(2).tolist() for a in "xy"}
            for j in ("met", "ankle", "knee", "hip", "hat")
        },
        "segment_angles_deg": {
            s: rng.uniform(0, 5, 4).round(2).tolist() for s in ("foot", "tibia", "femur", "hat")
        },
        "moments_Nm": {j: rng.uniform(0, 40, 4).round(2).tolist() for j in ("ankle", "knee", "hip")},
        "grf_percent_bw": {a: rng.uniform(0, 8, 4).round(2).tolist() for a in "xy"},
    }

    def flat(tree):
        return [v for leaf in tree.values() for v in (leaf.values() if isinstance(leaf, dict) else [leaf])]

    summary = {
        "segment_angle_deg": float(np.mean([v for v in flat(angle_rms) if v is not None])),
        "joint_centre_mm": float(
            np.mean([v for d in flat(jc) for v in d.values() if v is not None] or [np.nan])
        ),
        "moment_Nm": None,
        "grf_percent_bw": float(np.mean(flat(grf))),
    }
    start, to = cycle["start_s"], cycle["toe_off_s"]
    predicted = {"moments_Nm": {}, **predicted}  # the fit document's required field
    return {
        "schema": "gaitlab.fit.v1",
        "model": "sum",
        "subject_id": "?",
        "trial_sha256": trial["source"]["sha256"],
        "code_version": "test-fixture",
        "target": {"kind": "subject_trial", "channels": ["joint_centres"]},
        "cost": {"total": 1.0, "terms": {}},
        "timing": {"wall_s": 0.0, "evaluations": 0},
        "phases": [
            {"name": "ds phase 1", "start_s": start, "end_s": to},
            {"name": "ss", "start_s": to, "end_s": float(t[-1])},
        ],
        "solution": {},
        "predicted": predicted,
        "experimental": experimental,
        "rms": {
            "joint_centres_mm": jc,
            "segment_angles_deg": angle_rms,
            "moments_Nm": {},
            "grf_percent_bw": grf,
        },
        "discontinuities": disc,
        "summary": summary,
    }


def add_subject(
    app, code: str, height_m: float, mass_kg: float, trials: list[dict] = (), fit: dict | None = None
) -> None:
    with app.state.db.write() as session:
        subject = Subject(
            code=code,
            height_m=height_m,
            mass_kg=mass_kg,
            document={"schema": "gaitlab.subject.v1", "id": code, "height_m": height_m, "mass_kg": mass_kg},
        )
        session.add(subject)
        session.flush()
        for index, doc in enumerate(trials):
            sha = hashlib.sha256(f"{code}-{index}-{doc['source']['sha256']}".encode()).hexdigest()
            session.add(
                Trial(
                    subject_id=subject.id,
                    sha256=sha,
                    kind="walk",
                    file_name=Path(doc["source"]["path"]).name,
                    size_bytes=1,
                    file_format="c3d",
                    state=TrialState.processed,
                    result=doc,
                )
            )
        if fit is not None:
            session.add(Fit(subject_id=subject.id, model=fit["model"], document=fit, provenance={}))
