"""Sum-model fit of a real trial end to end: document, re-simulation, recomputed report numbers."""

from __future__ import annotations

import numpy as np
import pytest
from fit_helpers import fit_files

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import report, solution
from gaitlab.pipeline.fit.subject_fit import fit_subject
from tests.conftest import real_trial_path


@pytest.fixture(scope="module")
def pig_fit():
    subject = {
        "schema": "gaitlab.subject.v1",
        "id": "pig3",
        "height_m": 1.76,
        "mass_kg": 74.0,
        "static": str(real_trial_path("PiG_Calibration3_FF.c3d")),
        "trials": [str(real_trial_path("PiG_Motion3_FF.c3d"))],
    }
    return subject, fit_files(subject)


def test_document_has_the_contract_fields(pig_fit):
    _, doc = pig_fit
    for key in (
        "schema",
        "model",
        "subject_id",
        "trial_sha256",
        "code_version",
        "target",
        "cost",
        "timing",
        "phases",
        "solution",
        "predicted",
        "experimental",
        "rms",
        "discontinuities",
        "summary",
    ):
        assert key in doc
    assert doc["schema"] == "gaitlab.fit.v1" and doc["model"] == "sum"
    # PiG_Motion3_FF: the trailing MET rises (toe rise) before the lead foot is flat
    assert [p["name"] for p in doc["phases"]] == [
        "ds_heel_rocker",
        "ds_heel_toe_rocker",
        "ds_toe_rocker",
        "ss_foot_flat",
        "ss_heel_rise",
    ]
    assert all(o["success"] for o in doc["optimiser"])


def test_fit_meets_the_kinematic_goals_on_the_real_trial(pig_fit):
    _, doc = pig_fit
    assert doc["summary"]["joint_centre_mm"] <= 10.0  # goal; thesis mean 17.36 mm
    assert doc["summary"]["segment_angle_deg"] <= 2.0  # goal; thesis mean 2.64°


def test_resimulating_the_solution_reproduces_predicted_exactly(pig_fit):
    subject, doc = pig_fit
    again = solution.resimulate(doc["solution"], subject["mass_kg"])
    pred = doc["predicted"]
    assert again["time_s"] == pred["time_s"]
    for group in ("joint_centres_mm", "segment_angles_deg", "moments_Nm"):
        for name, series in pred[group].items():
            assert again[group][name] == series, (group, name)
    assert again["grf_percent_bw"] == pred["grf_percent_bw"]


def test_report_numbers_recomputed_from_the_trajectories(pig_fit):
    _, doc = pig_fit
    pred, exp = doc["predicted"], doc["experimental"]
    p = np.array(pred["joint_centres_mm"]["lead_knee"])[:, 0]
    m = np.array([row[0] for row in exp["joint_centres_mm"]["lead_knee"]["mean"]], float)
    assert doc["rms"]["joint_centres_mm"]["knee"]["lead_stance"]["x"] == pytest.approx(
        np.sqrt(np.mean((p - m) ** 2)), rel=1e-9
    )
    a = np.array(pred["segment_angles_deg"]["trail_tibia"])
    am = np.array(exp["segment_angles_deg"]["trail_tibia"]["mean"], float)
    assert doc["rms"]["segment_angles_deg"]["tibia"]["trail_swing"] == pytest.approx(
        np.sqrt(np.mean((a - am) ** 2)), rel=1e-9
    )
    # discontinuity at TO1 of the lead tibia = jump between the DS end and the SS start
    k = pred["phase"].index("ss_foot_flat")
    tibia = pred["segment_angles_deg"]["lead_tibia"]
    assert doc["discontinuities"]["segment_angles_deg"]["tibia"][0] == pytest.approx(
        abs(tibia[k - 1] - tibia[k])
    )
    assert report.summary(doc["rms"]) == pytest.approx(doc["summary"])


def test_experimental_moments_are_the_trial_documents_at_the_fit_instants(pig_fit):
    """`experimental.moments_Nm` is the chosen trial's own inverse dynamics (`sagittal.joint_moments_Nm`)
    at each `predicted.time_s` (toe-off twice), SD the stated default (one trial); the moment RMS
    of the report is recomputed from the two blocks."""
    from gaitlab.pipeline.fit.targets import DEFAULT_SD
    from gaitlab.pipeline.process import process_trial

    subject, doc = pig_fit
    trial = process_trial(subject["trials"][0], static_path=subject["static"])
    frame_of = {round(t, 6): k for k, t in enumerate(trial.sagittal.time_s)}
    frames = [frame_of[round(t, 6)] for t in doc["predicted"]["time_s"]]
    exp = doc["experimental"]["moments_Nm"]
    # the lab's inverse dynamics has no trailing-metatarsal moment; the DS model's toe rocker has
    assert set(exp) == set(doc["predicted"]["moments_Nm"]) - {"trail_met"}
    for name, channel in exp.items():
        assert channel["mean"] == [trial.sagittal.joint_moments_Nm[name][k] for k in frames], name
        assert channel["sd"] == [DEFAULT_SD["moments_Nm"]] * len(frames)
    assert len(frames) == len(set(frames)) + 1  # toe-off reported twice
    for joint, leg, side in (("ankle", "lead_stance", "lead"), ("hip", "trail_swing", "trail")):
        p = np.array(doc["predicted"]["moments_Nm"][f"{side}_{joint}"])
        m = np.array(exp[f"{side}_{joint}"]["mean"], float)
        assert doc["rms"]["moments_Nm"][joint][leg] == pytest.approx(np.sqrt(np.mean((p - m) ** 2)), rel=1e-9)
    assert "joint_moments_Nm" in doc["experimental_moments"] and "6 Hz" in doc["experimental_moments"]


def test_predicted_moments_have_the_sign_pattern_of_the_experimental(pig_fit):
    """A real fit: predicted and measured moments correlate positively in every channel (measured
    r = 0.35 … 0.99; a flipped sign convention would make them negative)."""
    _, doc = pig_fit
    for name, channel in doc["experimental"]["moments_Nm"].items():
        r = np.corrcoef(doc["predicted"]["moments_Nm"][name], np.array(channel["mean"], float))[0, 1]
        assert r > 0.2, (name, r)


def test_within_sd_moments_and_priors_are_reported(pig_fit):
    _, doc = pig_fit
    assert 0.0 <= doc["within_sd"]["joint_centres_mm.lead_knee.x"]["within_1sd"] <= 1.0
    assert (
        doc["within_sd"]["joint_centres_mm.lead_knee.x"]["within_2sd"]
        >= doc["within_sd"]["joint_centres_mm.lead_knee.x"]["within_1sd"]
    )
    assert doc["moment_prior"]["sd_Nm"] == 5.0
    assert set(doc["predicted"]["moments_Nm"]) == {
        "lead_ankle",
        "lead_knee",
        "lead_hip",
        "trail_hip",
        "trail_knee",
        "trail_ankle",
        "trail_met",
    }
    met = np.array(doc["predicted"]["moments_Nm"]["trail_met"])
    phase = np.array(doc["predicted"]["phase"])
    assert np.all(met[~np.isin(phase, ["ds_toe_rocker", "ds_heel_toe_rocker"])] == 0.0)  # no MET joint there
    assert np.abs(met[phase == "ds_toe_rocker"]).max() > 0.1
    assert doc["target"]["sd_source"] == "default"  # one trial: no trial-to-trial SD
    assert doc["warnings"] == []


def test_the_ridge_to_the_trials_moments_brings_the_fit_to_them_at_no_kinematic_cost(pig_fit):
    """The default pulls the moment nodes to the trial's own inverse dynamics (docs/fits.md, "Moments
    against the trial's inverse dynamics"); without it (the priors before 18 Dec 2026) the fit's
    moments sit much further from them while its joint centres and angles are about the same."""
    subject, doc = pig_fit
    assert doc["moment_prior"]["id_ridge_applied"] == ["ds", "ss"]
    off = fit_files(subject, settings={"id_ridge_sd_Nm_per_kg": None})
    assert off["moment_prior"]["id_ridge_applied"] == []
    on_s, off_s = doc["summary"], off["summary"]
    assert on_s["moment_Nm"] < 0.8 * off_s["moment_Nm"]  # measured 19.0 vs 30.7 N·m
    assert on_s["joint_centre_mm"] < off_s["joint_centre_mm"] + 0.5  # measured 4.39 vs 4.35 mm
    assert on_s["segment_angle_deg"] < off_s["segment_angle_deg"] + 0.2  # measured 1.12 vs 1.11°


def test_a_trial_without_moments_keeps_the_ds_ridge_to_zero(pig_trial):
    """No inverse dynamics to pull to (here: the trial's moments removed) → the stages keep the
    priors of a fit without it (the DS ridge towards 0), and the document says so."""
    subject, trial = pig_trial
    window = trial.sagittal.model_copy(update={"joint_moments_Nm": None})
    doc = fit_subject(subject, [trial.model_copy(update={"sagittal": window})]).model_dump(mode="json")
    assert doc["moment_prior"]["id_ridge_applied"] == []
    ds = next(s for s in doc["solution"]["stages"] if s["name"] == "ds")
    assert ds["magnitude_sd_Nm"] == doc["moment_prior"]["ds_magnitude_sd_Nm"]


def test_fit_is_deterministic(pig_fit):
    subject, doc = pig_fit
    again = fit_files(subject)
    assert again["predicted"] == doc["predicted"] and again["cost"] == doc["cost"]


def test_a_subject_without_trials_is_a_clear_error():
    with pytest.raises(GaitlabError, match="no walking trial"):
        fit_files({"schema": "gaitlab.subject.v1", "id": "x", "height_m": 1.7, "mass_kg": 70, "trials": []})


def test_missing_anthropometrics_is_a_clear_error():
    with pytest.raises(GaitlabError, match="mass_kg"):
        fit_files({"schema": "gaitlab.subject.v1", "id": "x", "height_m": 1.7, "trials": ["a.c3d"]})


def test_a_trial_without_a_half_cycle_is_a_clear_error():
    static = str(real_trial_path("PiG_Calibration3_FF.c3d"))
    with pytest.raises(GaitlabError, match="no usable half cycle"):
        fit_files(
            {"schema": "gaitlab.subject.v1", "id": "x", "height_m": 1.76, "mass_kg": 74, "trials": [static]}
        )


def test_unknown_model_is_a_clear_error():
    with pytest.raises(GaitlabError, match="unknown"):
        fit_subject(
            {"schema": "gaitlab.subject.v1", "id": "x", "height_m": 1.7, "mass_kg": 70}, [], model="model9"
        )


def test_no_trial_documents_is_a_clear_error():
    with pytest.raises(GaitlabError, match="no processed walking trial"):
        fit_subject({"schema": "gaitlab.subject.v1", "id": "x", "height_m": 1.7, "mass_kg": 70}, [])


@pytest.fixture(scope="module")
def pig_trial():
    from gaitlab.pipeline.documents.fit import Subject
    from gaitlab.pipeline.process_subject import process_for_subject

    subject = Subject(id="pig3", height_m=1.76, mass_kg=74.0)
    return subject, process_for_subject(
        subject, str(real_trial_path("PiG_Motion3_FF.c3d")), str(real_trial_path("PiG_Calibration3_FF.c3d"))
    )


def test_a_trial_processed_with_another_mass_is_a_clear_error(pig_trial):
    """The GRF % BW targets must be normalised by the model's own mass: a stored trial processed
    before the subject's mass changed (or with the file's) is refused, not fitted wrongly."""
    subject, trial = pig_trial
    with pytest.raises(
        GaitlabError, match=r"processed with a body weight of 725\.9 N .*not the subject's 80 kg"
    ):
        fit_subject(subject.model_copy(update={"mass_kg": 80.0}), [trial])


def test_a_bug_inside_the_fit_is_not_turned_into_a_user_error(pig_trial, monkeypatch):
    """A bug propagates as itself (the CLI exits 70, the worker retries it as a bug), never as a
    GaitlabError telling the user their input is wrong."""
    from gaitlab.pipeline.fit import sum_model

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(sum_model, "fit_stage_robust", broken)
    subject, trial = pig_trial
    with pytest.raises(ZeroDivisionError):
        fit_subject(subject, [trial])


def test_the_fit_takes_trial_documents_and_returns_a_typed_document(pig_trial, pig_fit):
    """The same fit from a processed trial document (what the service stores) as from the files."""
    from gaitlab.pipeline.documents.fit import FitDocument

    subject, trial = pig_trial
    doc = fit_subject(subject, [trial])
    assert isinstance(doc, FitDocument)
    assert doc.summary.joint_centre_mm == pig_fit[1]["summary"]["joint_centre_mm"]
    assert doc.trial_sha256 == trial.source.sha256 and doc.target["trial"] == trial.source.path


def test_a_qualisys_fit_has_experimental_moments_from_the_subjects_height_and_mass():
    """Qualisys.c3d carries no height or mass: the subject document's reach processing, so the
    trial has inverse-dynamics moments, the fit a moment RMS, and the GRF %BW targets use the
    model's mass (63 kg)."""
    subject = {
        "schema": "gaitlab.subject.v1",
        "id": "qual",
        "height_m": 1.70,
        "mass_kg": 63.0,
        "trials": [str(real_trial_path("Qualisys.c3d"))],
    }
    doc = fit_files(subject)
    assert doc["summary"]["moment_Nm"] is not None and 0.0 < doc["summary"]["moment_Nm"] < 100.0
    assert set(doc["experimental"]["moments_Nm"]) >= {
        "lead_ankle",
        "lead_knee",
        "lead_hip",
        "trail_ankle",
        "trail_knee",
        "trail_hip",
    }
    assert doc["rms"]["moments_Nm"]["ankle"]["lead_stance"] is not None


def test_legs_of_different_lengths_are_reported():
    """PlugInC3D.c3d's legs differ by 13 % (its markers' own 3-D KNE–ANK distances: 458 vs 525 mm);
    the model's legs are their mean, and the fit says so. The other real trials' legs agree."""
    from gaitlab.pipeline.fit import subject_fit as sf
    from gaitlab.pipeline.process import process_trial

    plug = process_trial(real_trial_path("PlugInC3D.c3d"), subject_height_mm=1750, subject_mass_kg=70)
    lengths = sf.lengths_by_side(plug)
    lead, trail = lengths["tibia"]
    assert trail - lead > 0.05  # 457 vs 522 mm
    warned = sf.asymmetry_warnings(plug)
    assert [w.split()[2] for w in warned] == ["tibia", "femur"]  # the feet differ by 10 mm only
    assert sf.lengths_from_trial(plug)["tibia"] == pytest.approx((lead + trail) / 2)
    pig = process_trial(real_trial_path("PiG_Motion3_FF.c3d"), subject_height_mm=1760, subject_mass_kg=74)
    assert sf.asymmetry_warnings(pig) == []


def test_the_sum_model_gives_uneven_legs_their_own_lengths():
    """PlugInC3D's Sum fit with each leg's lengths (measured 1.72° / 5.65 mm / 2.46 %BW; with the
    legs' mean 8.73° / 22.7 mm); re-simulating its solution reproduces `predicted`."""
    subject = {
        "schema": "gaitlab.subject.v1",
        "id": "plug",
        "height_m": 1.75,
        "mass_kg": 70.0,
        "trials": [str(real_trial_path("PlugInC3D.c3d"))],
    }
    doc = fit_files(subject)
    lengths = doc["solution"]["segment_lengths_m"]
    assert lengths["trail_tibia"] - lengths["tibia"] > 0.05
    assert any("each leg's own lengths" in w for w in doc["warnings"])
    s = doc["summary"]
    assert s["segment_angle_deg"] < 2.0 and s["joint_centre_mm"] < 10.0 and s["grf_percent_bw"] < 3.0
    again = solution.resimulate(doc["solution"], subject["mass_kg"])
    assert again["joint_centres_mm"] == doc["predicted"]["joint_centres_mm"]
