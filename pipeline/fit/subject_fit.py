"""`fit_subject`: a subject and its processed trials (`TrialDocument`s) in, a `gaitlab.fit.v1`
`FitDocument` out (thesis §6.3.8). Nothing here reads or processes a file: the CLI composes
process → fit (`gaitlab.pipeline.process_subject`), the service passes its stored trial documents."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from gaitlab.pipeline.body.anthropometry import segment_parameters
from gaitlab.pipeline.documents.fit import FitDocument, Subject, subject_document
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import (
    continuous_model,
    engine_resim,
    report,
    solution,
    sum_model,
)
from gaitlab.pipeline.fit import targets as tg
from gaitlab.pipeline.fit.phase_models import toe_link

CODE_VERSION = "gaitlab-fit 0.1 (direct multiple shooting, CasADi/IPOPT, Gauss-Newton)"


def _median_length_m(doc, a: str, b: str) -> float:
    if a not in doc.sagittal.joint_centres_mm or b not in doc.sagittal.joint_centres_mm:
        return float("nan")
    pa = np.array([[np.nan, np.nan] if p is None else p for p in doc.sagittal.joint_centres_mm[a]], float)
    pb = np.array([[np.nan, np.nan] if p is None else p for p in doc.sagittal.joint_centres_mm[b]], float)
    return float(np.nanmedian(np.hypot(*(pa - pb).T)) / 1000.0)


def lengths_by_side(doc) -> dict[str, tuple[float, float]]:
    """{segment: (lead, trail)} sagittal lengths (m): median joint-centre distances over the window."""
    ends = {"foot": ("met", "ankle"), "tibia": ("ankle", "knee"), "femur": ("knee", None)}
    return {
        k: (
            _median_length_m(doc, f"lead_{a}", f"lead_{b}" if b else "hip"),
            _median_length_m(doc, f"trail_{a}", f"trail_{b}" if b else "hip"),
        )
        for k, (a, b) in ends.items()
    }


def lengths_from_trial(doc) -> dict[str, float]:
    """Sagittal segment lengths (m) of the symmetric model (thesis §6.3.6: both legs' mean)."""
    return {k: float(np.mean(v)) for k, v in lengths_by_side(doc).items()}


ASYMMETRY_WARN, ASYMMETRY_WARN_M = 0.05, 0.020


def asymmetry_warnings(doc) -> list[str]:
    """A line per segment whose two legs differ by more than 5 % and 20 mm in the trial (the real
    trials' feet differ by 10 mm, 5–7 %: marker placement on a short segment). PlugInC3D.c3d: tibia
    457 vs 522 mm (its markers' own 3-D KNE–ANK distances: 458 vs 525 mm); with the legs' mean its
    Sum fit was 8.7° / 22.7 mm, with each leg's own lengths 1.7° / 5.7 mm."""
    out = []
    for name, (lead, trail) in lengths_by_side(doc).items():
        limit = max(ASYMMETRY_WARN * (lead + trail) / 2, ASYMMETRY_WARN_M)
        if np.isfinite(lead) and np.isfinite(trail) and abs(lead - trail) > limit:
            out.append(
                f"the trial's {name} lengths differ between the legs ({1000 * lead:.0f} mm lead, "
                f"{1000 * trail:.0f} mm trailing, {200 * abs(lead - trail) / (lead + trail):.0f} %): "
                "check the marker placement"
            )
    return out


BODY_WEIGHT_TOLERANCE = 0.005  # relative: the trial's body weight vs the subject's mass × g


def check_trials(subject: Subject, trials: Sequence[TrialDocument]) -> None:
    """GaitlabError unless there is a trial and every trial was processed with the subject's mass
    (its GRF % BW targets and experimental moments are normalised by the model's own mass). A trial
    without a half cycle has no body weight; `targets.from_documents` says what it lacks."""
    if not trials:
        raise GaitlabError(f"subject {subject.id!r} has no processed walking trial; process one first")
    weight_N = subject.mass_kg * solution.G
    for doc in filter(tg.usable, trials):
        bw = doc.body_weight
        if (
            bw is None
            or bw.source != "subject"
            or abs(bw.newton - weight_N) > BODY_WEIGHT_TOLERANCE * weight_N
        ):
            found = "no body weight" if bw is None else f"a body weight of {bw.newton:.1f} N ({bw.source})"
            raise GaitlabError(
                f"trial {doc.source.path} was processed with {found}, not the subject's "
                f"{subject.mass_kg:g} kg ({weight_N:.1f} N): process it with the subject's "
                "height and mass (the subject document's, gaitlab.pipeline.process_subject)"
            )


def _experimental(pred: dict, t: tg.Targets) -> dict:
    idx = np.searchsorted(t.time_s, np.asarray(pred["time_s"]) - 1e-9)

    def ms(key):
        return {
            "mean": [None if not np.isfinite(v) else float(v) for v in t.mean[key][idx]],
            "sd": [float(v) for v in t.sd[key][idx]],
        }

    out: dict[str, Any] = {
        "joint_centres_mm": {},
        "segment_angles_deg": {},
        "grf_percent_bw": {"lead": {}, "trail": {}},
    }
    for name in tg.JOINT_CENTRES:
        if ("joint_centres_mm", name, "x") in t.mean:
            x, y = ms(("joint_centres_mm", name, "x")), ms(("joint_centres_mm", name, "y"))
            out["joint_centres_mm"][name] = {
                "mean": [list(p) for p in zip(x["mean"], y["mean"], strict=True)],
                "sd": [list(p) for p in zip(x["sd"], y["sd"], strict=True)],
            }
    for name in tg.SEGMENTS:
        if ("segment_angles_deg", name, "") in t.mean:
            out["segment_angles_deg"][name] = ms(("segment_angles_deg", name, ""))
    for side in ("lead", "trail"):
        for c in "xy":
            out["grf_percent_bw"][side][c] = ms(("grf_percent_bw", side, c))
    out["moments_Nm"] = {
        name: ms(("moments_Nm", name, "")) for name in tg.MOMENTS if ("moments_Nm", name, "") in t.mean
    }
    return out


def fit_subject(
    subject: Subject | Mapping[str, Any],
    trials: Sequence[TrialDocument],
    *,
    model: str = "sum",
    seed: int = 0,
    progress: Callable[[float, str], None] | None = None,
    settings: dict | None = None,
) -> FitDocument:
    """Fit `trials[0]` (the others give the trial-to-trial SD); returns the `gaitlab.fit.v1` document.

    `subject`: a `Subject` (or a gaitlab.subject.v1 mapping; its paths are not read); `trials`: the
    subject's trials processed with its height and mass (`check_trials`). `settings`: overrides of
    `sum_model.FitSettings` fields (e.g. {"ds_magnitude_sd_Nm": None} to drop the DS ridge and
    {"id_ridge_sd_Nm_per_kg": None} the ridge to the trial's own moments, as the recovery test does) and `continuous_prior_sd_Nm` (the Continuous model's moment prior, default
    `continuous_model.PRIOR_SD_NM`); default: none. A user-fixable problem is a GaitlabError;
    anything else is a bug and propagates as such."""
    t_start = time.perf_counter()
    say = progress or (lambda f, m: None)
    subj = subject if isinstance(subject, Subject) else subject_document(subject)
    if model not in ("sum", "continuous"):
        raise GaitlabError(f"model {model!r} is unknown; use 'sum' or 'continuous'")
    check_trials(subj, trials)
    cfg, cont_prior = _settings(settings or {}, subj)
    chosen, t, segs, hat_m, lengths = prepare(subj, trials, per_side=model == "sum")
    fit = _run(_plan(model, t, segs, hat_m, seed, cont_prior), cfg, segs, hat_m, say)
    fit["warnings"][:0] = _model_warnings(subj, chosen, t, segs)
    say(0.9, "reporting")
    pred = solution.predicted_block(fit["runs"], subj.mass_kg)
    exp = _experimental(pred, t)
    doc = _document(model, subj, chosen, t, cfg, fit, pred, exp, lengths)
    doc["timing"] = {
        "wall_s": time.perf_counter() - t_start,
        "evaluations": int(sum(r.iterations for r in fit["results"])),
    }
    say(1.0, "done")
    return FitDocument.model_validate(doc)


def _settings(settings: dict, subj: Subject) -> tuple[sum_model.FitSettings, float]:
    """(FitSettings, Continuous prior SD N·m) from the caller's overrides."""
    settings = dict(settings)
    cont_prior = settings.pop("continuous_prior_sd_Nm", continuous_model.PRIOR_SD_NM)
    unknown = set(settings) - set(sum_model.FitSettings.__dataclass_fields__) | (
        {"body_weight_N"} & set(settings)
    )
    if unknown:
        raise GaitlabError(
            f"unknown fit setting(s) {sorted(unknown)}; see gaitlab.pipeline.fit.sum_model.FitSettings "
            "(and continuous_prior_sd_Nm)"
        )
    return sum_model.FitSettings(**settings, body_weight_N=subj.mass_kg * solution.G), cont_prior


def prepare(subj: Subject, trials: Sequence[TrialDocument], per_side: bool = False):
    """(chosen trial document, targets, segments, hip→HAT-CM m, lengths m) of `trials[0]`. `per_side`:
    a trial whose legs differ (`asymmetry_warnings`) gets each leg's own lengths (`trail_*`
    segments), else both legs have their mean (thesis §6.3.6); only the Sum model can take that
    (the Continuous model mirrors one leg onto the other)."""
    chosen = trials[0]
    t = tg.from_documents(chosen, trials[1:])
    given = subj.lengths_m()
    lengths = given or lengths_from_trial(chosen)
    segs = segment_parameters(
        subj.height_m, subj.mass_kg, {k: v for k, v in lengths.items() if k in ("foot", "tibia", "femur")}
    )
    if per_side and not given and asymmetry_warnings(chosen):
        sides = lengths_by_side(chosen)
        lead, trail = ({k: v[i] for k, v in sides.items()} for i in (0, 1))
        segs.update(segment_parameters(subj.height_m, subj.mass_kg, lead))
        segs.update(
            {
                f"trail_{k}": v
                for k, v in segment_parameters(subj.height_m, subj.mass_kg, trail).items()
                if k in trail
            }
        )
        lengths = {**lead, **{f"trail_{k}": v for k, v in trail.items()}}
    if lengths.get("toe"):  # else the DS fit fits it to the trial (§5.3.3)
        segs["toe"] = toe_link(lengths["toe"])
    hat_m = _median_length_m(chosen, "hat_cm", "hip")
    if not np.isfinite(hat_m) or hat_m <= 0:  # no HAT CM in the trial: Winter's (Table A.1)
        hat_m = segs["hat"].d_m
    return chosen, t, segs, hat_m, lengths


def _model_warnings(subj, chosen, t, segs) -> list[str]:
    """What the user should know about how the model was built from this trial."""
    out = []
    if not sum_model.has_hat_cm(t):
        out.append(
            "the trial has no HAT centre of mass (no hip centres or no subject height): the HAT is "
            "held upright by a 0 ± 5° angle target instead (thesis §4.5.3)"
        )
    if not subj.lengths_m() and (uneven := asymmetry_warnings(chosen)):
        out += uneven + [
            "the Sum model was given each leg's own lengths"
            if "trail_femur" in segs
            else "the Continuous model mirrors one leg onto the other, so both its legs have the mean "
            "lengths: expect larger errors (or give segment_lengths_m)"
        ]
    return out


def _fit_and_resimulate(make, cfg):
    """(stage, result, engine runs, warnings) of one planned stage. A stage with the DS toe rocker
    (Phase 3) that does not converge or cannot be re-simulated is fitted again without it (the
    trailing MET held through double support), and the warnings say so."""
    stage, fit = make(cfg)
    res, notes = fit()
    toe = any(sub.model.has_toe for sub in stage.subphases)
    failure = None if res.success or not toe else f"did not converge ({res.message})"
    if failure is None:
        try:
            runs = engine_resim.run_stage(stage, res.states[0][0], res.nodes_Nm, [x[0] for x in res.states])
            return stage, res, runs, notes
        except GaitlabError as error:
            if not toe:
                raise
            failure = str(error)
    stage, res, runs, notes = _fit_and_resimulate(make, replace(cfg, toe_rocker=False))
    return (
        stage,
        res,
        runs,
        [
            (
                f"{stage.name}: the fit with the trailing toe rocker (DS Phase 3, §5.3.3) "
                f"{failure}; shown is the fit with the trailing MET held through double "
                "support"
            )
        ]
        + notes,
    )


def _run(plan, cfg, segs, hat_m, say) -> dict:
    """Fit every stage of the plan and re-simulate it through the engine."""
    out: dict[str, list[Any]] = {
        "stages": [],
        "runs": [],
        "results": [],
        "solution": [],
        "warnings": [],
        "gaps": [],
    }
    for frac, name, make in plan:
        say(frac, f"fitting {name}")
        stage, res, runs, notes = _fit_and_resimulate(make, cfg)
        starts = [x[0] for x in res.states]
        out["warnings"] += notes
        out["stages"].append(stage)
        out["runs"].append(runs)
        out["results"].append(res)
        out["gaps"].append(engine_resim.boundary_gaps(stage, runs))
        out["solution"].append(
            solution.stage_to_dict(stage, res.states[0][0], res.nodes_Nm, segs, hat_m, starts)
        )
    return out


def _document(model, subj, chosen, t, cfg, fit, pred, exp, lengths) -> dict:
    rms = report.rms(pred, exp)
    return {
        "schema": "gaitlab.fit.v1",
        "model": model,
        "subject_id": subj.id,
        "trial_sha256": chosen.source.sha256,
        "code_version": CODE_VERSION,
        "target": {
            "kind": "subject_trial",
            "trial": chosen.source.path,
            "channels": list(cfg.groups),
            "sd_source": t.sd_source,
            "n_trials": t.n_trials,
            "default_sd": tg.DEFAULT_SD,
        },
        "cost": _cost(fit["results"]),
        "phases": _phases(fit["stages"]),
        "solution": {
            "stages": fit["solution"],
            "mass_kg": subj.mass_kg,
            "segment_lengths_m": lengths,
            "resimulated_with": "engine",  # dynamics.simulation.simulate: the only re-simulation
        },
        "predicted": pred,
        "experimental": exp,
        "rms": rms,
        "discontinuities": report.discontinuities(pred),
        "discontinuities_trial": report.trial_discontinuities(pred, exp),
        "within_sd": report.within_sd_fractions(pred, exp),
        "summary": report.summary(rms),
        "optimiser": [
            {
                "stage": s.name,
                "success": r.success,
                "status": r.message,
                "iterations": r.iterations,
                "wall_s": r.wall_s,
                "boundary_gaps_rad": gap,
            }
            for s, r, gap in zip(fit["stages"], fit["results"], fit["gaps"], strict=True)
        ],
        "warnings": fit["warnings"],
        "moment_prior": {
            "kind": "second difference of moment nodes",
            "sd_Nm": fit["stages"][-1].prior_sd_Nm,
            "ds_magnitude_sd_Nm": cfg.ds_magnitude_sd_Nm,
            "id_ridge_sd_Nm_per_kg": cfg.id_ridge_sd_Nm_per_kg,
            "id_ridge_stages": list(cfg.id_ridge_stages),
            "id_prior_about_reference": list(cfg.id_prior_about_reference),
            "id_ridge_applied": [s.name for s in fit["stages"] if s.reference_nodes_Nm is not None],
        },
        "experimental_moments": "the trial document's sagittal.joint_moments_Nm: planar Newton-Euler "
        "inverse dynamics of each leg bottom-up from its measured GRF at its COP "
        f"({_moments_filter(chosen)}); SD as the other channels",
    }


def _moments_filter(doc) -> str:
    f = doc.moments_filter
    return "raw positions" if f is None else f"positions low-passed: {f.kind}, {f.cutoff_hz:g} Hz"


def _plan(model, t, segs, hat_m, seed, continuous_prior_sd_Nm=continuous_model.PRIOR_SD_NM):
    """[(progress fraction, stage name, make(cfg) -> (stage, fit() -> (StageResult, warnings)))]."""
    if model == "continuous":

        def make_cont(cfg):
            stage = continuous_model.continuous_stage(t, segs, hat_m, cfg, continuous_prior_sd_Nm)

            def fit_cont():
                _, res = continuous_model.fit_continuous(t, segs, hat_m, cfg, stage)
                notes = [] if res.success else [f"continuous: the optimiser did not converge ({res.message})"]
                return res, notes

            return stage, fit_cont

        return [(0.3, "continuous", make_cont)]

    def maker(build):
        def make(cfg):
            stage = build(t, segs, hat_m, cfg)
            return stage, lambda: sum_model.fit_stage_robust(stage, t, cfg, seed=seed)

        return make

    return [(0.3, "ds", maker(sum_model.ds_stage)), (0.6, "ss", maker(sum_model.ss_stage))]


def _cost(results) -> dict:
    terms = {}
    for r, name in zip(results, ("ds", "ss") if len(results) == 2 else ("continuous",), strict=True):
        for key, v in r.terms.items():
            terms[f"{name}.{'.'.join(p for p in key[1:] if p)}"] = float(np.sqrt(v))
    return {
        "total": float(sum(terms.values())),
        "objective_least_squares": float(sum(r.objective for r in results)),
        "definition": "Eq. 4.22: sum over channels and stages of Eq. 4.21 RMS in SDs",
        "terms": terms,
    }


def _phases(stages) -> list[dict]:
    return [
        {"name": s.model.name, "start_s": float(s.time_s[0]), "end_s": float(s.time_s[-1])}
        for st in stages
        for s in st.subphases
    ]
