"""How early the fits stop, against a strict solve: `python tools/fit_stopping.py [SUBJECT_FOLDER...]`.

For each Sum stage (DS, SS) of the shipped PiG trial (and of every `gaitlab study` subject folder
given: STUDY/trials/<id>/ with STUDY/manifest.json), solves it twice: as the fits do
(`multiple_shooting.ACCEPTABLE`, the settled-objective stop, then `feasible`), and strictly (IPOPT to
its constraint tolerance 1e-8 with the objective's relative change < 1e-9 over 5 iterations, no
settled stop: the settings before 18 Dec 2026). Prints iterations, the objective's relative
difference and the largest moment-node difference (N·m). docs/fits.md quotes its output."""

import json
import sys
from pathlib import Path

import numpy as np

from gaitlab.pipeline.documents.fit import subject_document
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.fit import multiple_shooting as ms
from gaitlab.pipeline.fit import solution, subject_fit, sum_model
from gaitlab.pipeline.process_subject import process_subject

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
STRICT = {
    "acceptable_tol": 1e-3,
    "acceptable_constr_viol_tol": 1e-8,
    "acceptable_obj_change_tol": 1e-9,
    "acceptable_iter": 5,
}


def _subjects(folders: list[str]):
    pig = subject_document(
        {
            "schema": "gaitlab.subject.v1",
            "id": "pig3",
            "height_m": 1.76,
            "mass_kg": 74.0,
            "static": str(DATA / "PiG_Calibration3_FF.c3d"),
            "trials": [str(DATA / "PiG_Motion3_FF.c3d")],
        }
    )
    yield pig, process_subject(pig)
    for folder in map(Path, folders):
        study = json.loads((folder.parent.parent / "manifest.json").read_text())
        subject = subject_document(next(s for s in study["subjects"] if s["id"] == folder.name))
        yield (
            subject,
            [TrialDocument.model_validate_json(f.read_text()) for f in sorted(folder.glob("*.json"))],
        )


def _solve(stage, t, cfg, strict: bool):
    saved = ms.ACCEPTABLE, ms.SETTLED_ITERATIONS
    if strict:
        ms.ACCEPTABLE, ms.SETTLED_ITERATIONS = STRICT, 10**9
    try:
        return sum_model.fit_stage(stage, t, cfg)
    finally:
        ms.ACCEPTABLE, ms.SETTLED_ITERATIONS = saved


def main() -> None:
    for subject, trials in _subjects(sys.argv[1:]):
        _, t, segs, hat_m, _ = subject_fit.prepare(subject, trials, per_side=True)
        cfg = sum_model.FitSettings(body_weight_N=subject.mass_kg * solution.G)
        for build in (sum_model.ds_stage, sum_model.ss_stage):
            stage = build(t, segs, hat_m, cfg)
            fast, strict = _solve(stage, t, cfg, False), _solve(stage, t, cfg, True)
            print(
                f"{subject.id} {stage.name}: iterations {fast.iterations} vs strict {strict.iterations} "
                f"({fast.message} / {strict.message}); objective {fast.objective / strict.objective - 1:+.1e} "
                f"relative; nodes max |Δ| {np.abs(fast.nodes_Nm - strict.nodes_Nm).max():.3f} N·m"
            )


if __name__ == "__main__":
    main()
