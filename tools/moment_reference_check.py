"""Check the trial documents' joint moments (our planar inverse dynamics, the fit's moment reference)
against the moments the lab's software exported into the same C3D files (Plug-in Gait / CGM
`*AnkleMoment`, `*KneeMoment`, `*HipMoment`: the sagittal component, N·mm/kg, × body mass).
Usage: python tools/moment_reference_check.py [MANIFEST.csv] (default: PiG_Motion3_FF, walk.c3d and
../shared/data/cohort-dev). Prints per trial and joint the RMS difference (N·m) and Pearson r.
docs/fits.md ("Moments against the trial's inverse dynamics") quotes its output."""

import csv
import sys
from pathlib import Path

import ezc3d
import numpy as np

from gaitlab.pipeline.documents.fit import subject_document
from gaitlab.pipeline.process_subject import process_subject

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
SIGN = {"ankle": -1.0, "knee": 1.0, "hip": -1.0}  # Plug-in Gait's sagittal sign → the contract's


def subjects(manifest: Path | None):
    yield {
        "id": "PiG",
        "height_m": 1.76,
        "mass_kg": 74.0,
        "static": str(REAL / "PiG_Calibration3_FF.c3d"),
        "trials": [str(REAL / "PiG_Motion3_FF.c3d")],
    }
    yield {
        "id": "walk",
        "height_m": 1.639,
        "mass_kg": 73.4,
        "trials": [str(REPO / "tests" / "data" / "walk.c3d")],
    }
    manifest = manifest or REPO.parent / "shared" / "data" / "cohort-dev" / "manifest.csv"
    if manifest.is_file():
        for row in csv.DictReader(manifest.open()):
            yield {
                "id": row["subject"],
                "height_m": float(row["height_m"]),
                "mass_kg": float(row["mass_kg"]),
                "static": str(manifest.parent / row["static"]),
                "trials": [str(manifest.parent / row["trial"])],
            }


def lab_moments(path: str) -> tuple[dict, float]:
    c = ezc3d.c3d(path)
    point = c["parameters"]["POINT"]
    labels = point["LABELS"]["value"] + point.get("LABELS2", {"value": []})["value"]
    return {
        label: c["data"]["points"][0, i, :] for i, label in enumerate(labels) if label.endswith("Moment")
    }, float(c["header"]["points"]["frame_rate"])


def main() -> None:
    manifest = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    diffs = []
    for s in subjects(manifest):
        doc = process_subject(subject_document({"schema": "gaitlab.subject.v1", **s}))[0]
        if doc.sagittal is None or not doc.sagittal.joint_moments_Nm:
            print(f"{s['id']:8s} no moments")
            continue
        lab, rate = lab_moments(s["trials"][0])
        frames = np.round(np.asarray(doc.sagittal.time_s) * rate).astype(int)
        lead = doc.cycle.lead_side
        cells = []
        for role, side in (("lead", lead), ("trail", "left" if lead == "right" else "right")):
            for joint in ("ankle", "knee", "hip"):
                key = f"{side[0].upper()}{joint.capitalize()}Moment"
                if key not in lab:
                    continue
                ours = np.array(
                    [np.nan if v is None else v for v in doc.sagittal.joint_moments_Nm[f"{role}_{joint}"]]
                )
                theirs = SIGN[joint] * lab[key][frames] / 1000.0 * s["mass_kg"]
                ok = np.isfinite(ours) & np.isfinite(theirs) & (theirs != 0)
                if ok.sum() < 4:
                    continue
                rms = float(np.sqrt(np.mean((ours[ok] - theirs[ok]) ** 2)))
                diffs.append(rms)
                cells.append(f"{role}_{joint} {rms:5.1f} N·m r {np.corrcoef(ours[ok], theirs[ok])[0, 1]:.2f}")
        print(f"{s['id']:8s} " + " | ".join(cells))
    print(f"mean RMS difference {np.mean(diffs):.2f} N·m over {len(diffs)} joint curves")


if __name__ == "__main__":
    main()
