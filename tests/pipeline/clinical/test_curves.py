"""Clinical gait curves (issue 14): cycles per side, clinical angles, moments, powers, the table.

Independent checks on PiG_Motion3_FF.c3d, whose file holds Vicon Plug-in Gait's own outputs
(LHipAngles…, LKneeMoment…, LAnklePower…, read here with ezc3d, not with gaitlab's reader):
- the angle definitions fed with Plug-in Gait's own segment frames (its PELO/PELA/PELL/PELP, FEO/FEL/
  FEP, TIO/TIL, FOO/FOP virtual markers) reproduce its sagittal angles (< 1°; measured 0.000°);
- the moments fed with Plug-in Gait's joint centres match its ankle moment within 0.05 N·m/kg RMS
  (measured 0.020); knee and hip within 0.15 (measured 0.07–0.12: Winter's vs Dempster's segment
  parameters and the planar vs 3-D recursion);
- gaitlab's own joint centres (Harrington hips, lateral markers) give the same shapes (r > 0.98);
  pelvis tilt equals Plug-in Gait's; hip, knee and ankle are offset by the joint-centre definitions
  (hip 3.0–3.5°, knee 6.6–8.7°, ankle −0.5–4.1°): docs/processing.md has the figures.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from gaitlab.pipeline.clinical.angles import clinical_angles_deg, unit
from gaitlab.pipeline.clinical.curves import PERCENT, clinical_block, pool_clinical
from gaitlab.pipeline.clinical.frames import clinical_frames
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.kinematics.markers import resolve_markers
from gaitlab.pipeline.process import analyse_gait, floor_mm, prepare_trial, process_trial

from data_paths import real_trial_path

ezc3d = pytest.importorskip("ezc3d")
ANGLES = {
    "pelvis_tilt_deg": "PelvisAnglesV",
    "hip_flexion_deg": "HipAnglesV",
    "knee_flexion_deg": "KneeAnglesV",
    "ankle_dorsiflexion_deg": "AnkleAnglesV",
}
MOMENTS = {
    "hip_extensor_moment_Nm_kg": "HipMoment",
    "knee_extensor_moment_Nm_kg": "KneeMoment",
    "ankle_plantarflexor_moment_Nm_kg": "AnkleMoment",
}


@pytest.fixture(scope="module")
def pig():
    path = real_trial_path("PiG_Motion3_FF.c3d")
    c3d = ezc3d.c3d(str(path))
    labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
    points = c3d["data"]["points"][:3]
    return SimpleNamespace(
        path=path,
        get=lambda name: points[:, labels.index(name), :].T.astype(float),
        time_s=np.arange(points.shape[2]) / c3d["header"]["points"]["frame_rate"],
    )


@pytest.fixture(scope="module")
def pig_document(pig):
    return process_trial(pig.path, static_path=real_trial_path("PiG_Calibration3_FF.c3d"))


def _pig_at(pig, cycle, name, component=0, scale=1.0):
    times = cycle.start_s + PERCENT / 100.0 * (cycle.end_s - cycle.start_s)
    return np.interp(times, pig.time_s, pig.get(name)[:, component]) * scale


def test_angle_definitions_reproduce_plug_in_gait_from_its_own_segment_frames(pig):
    g = pig.get
    rotation = np.stack(
        [unit(g("PELA") - g("PELO")), unit(g("PELP") - g("PELO")), -unit(g("PELL") - g("PELO"))], axis=2
    )
    for s in "LR":  # Plug-in Gait's L axes point to the subject's left on both legs
        points = {
            "hip": g(s + "FEP"),
            "knee": g(s + "FEO"),
            "ankle": g(s + "TIO"),
            "heel": g(s + "FOP"),
            "toe": g(s + "FOO"),
            "thigh_right": -unit(g(s + "FEL") - g(s + "FEO")),
            "shank_right": -unit(g(s + "TIL") - g(s + "TIO")),
        }
        ours = clinical_angles_deg(rotation, points, np.array([0, 0, 1.0]), np.array([0, 1.0, 0]), "left")
        for channel, label in ANGLES.items():
            reference = g(s + label)[:, 0]
            assert np.nanmax(np.abs(ours[channel] - reference)) < 1.0, (s, channel)
            assert np.ptp(reference[np.isfinite(reference)]) > 2.0  # a real curve, not zeros


def test_several_cycles_per_side_on_the_real_trials(pig_document):
    counts = {}
    for name in ("PlugInC3D.c3d", "walk.c3d", "Qualisys.c3d"):
        sides = process_trial(real_trial_path(name)).clinical.sides
        counts[name] = (sides["left"].n_cycles, sides["right"].n_cycles)
    sides = pig_document.clinical.sides
    counts["PiG_Motion3_FF.c3d"] = (sides["left"].n_cycles, sides["right"].n_cycles)
    # PiG: the file's own Foot Strike events give 2 left and 2 right cycles; the first right one
    # (0.07 s) is the file's event (too near the trial's start for Zeni's method)
    assert counts == {
        "PiG_Motion3_FF.c3d": (2, 2),
        "PlugInC3D.c3d": (2, 2),
        "walk.c3d": (1, 1),
        "Qualisys.c3d": (1, 1),
    }
    assert (sides["left"].n_kinetic_cycles, sides["right"].n_kinetic_cycles) == (2, 1)


def test_cycle_events_match_the_files_own_events(pig_document, pig):
    c3d = ezc3d.c3d(str(pig.path))
    events = c3d["parameters"]["EVENT"]
    start = c3d["header"]["points"]["first_frame"] / c3d["header"]["points"]["frame_rate"]
    strikes = {
        side: sorted(
            t - start
            for s, label, t in zip(
                events["CONTEXTS"]["value"],
                events["LABELS"]["value"],
                events["TIMES"]["value"][1],
                strict=True,
            )
            if label == "Foot Strike" and s.lower() == side
        )
        for side in ("left", "right")
    }
    for cycle in pig_document.clinical.cycles:
        assert min(abs(np.array(strikes[cycle.side]) - cycle.start_s)) < 0.03
        assert min(abs(np.array(strikes[cycle.side]) - cycle.end_s)) < 0.05


def test_moments_from_plug_in_gait_joint_centres_match_its_inverse_dynamics(pig):
    trial = read_trial(pig.path)
    markers = resolve_markers(trial)
    gait = analyse_gait(trial, markers)
    g = pig.get
    by_side = {
        side: {
            "hip": g(s + "FEP"),
            "knee": g(s + "FEO"),
            "ankle": g(s + "TIO"),
            "met": g(s + "TOE"),
            "heel": g(s + "HEE"),
            "toe": g(s + "TOE"),
        }
        for side, s in (("left", "L"), ("right", "R"))
    }
    block = clinical_block(
        trial,
        markers,
        gait,
        SimpleNamespace(by_side=by_side),
        mass_kg=74.0,
        height_mm=1760.0,
        floor_mm=gait.floor_mm,
    )
    kinetic = [c for c in block.cycles if c.kinetics]
    assert len(kinetic) == 3
    for cycle in kinetic:
        s = "L" if cycle.side == "left" else "R"
        rms = {
            channel: float(
                np.sqrt(
                    np.nanmean(
                        (np.array(cycle.curves[channel], float) - _pig_at(pig, cycle, s + label, 0, 1e-3))
                        ** 2
                    )
                )
            )
            for channel, label in MOMENTS.items()
        }  # PiG moments: N·mm/kg
        assert rms["ankle_plantarflexor_moment_Nm_kg"] < 0.05, rms
        assert rms["knee_extensor_moment_Nm_kg"] < 0.15 and rms["hip_extensor_moment_Nm_kg"] < 0.15, rms
        power = np.array(cycle.curves["ankle_power_W_kg"], float)
        assert np.sqrt(np.nanmean((power - _pig_at(pig, cycle, s + "AnklePower", 2)) ** 2)) < 0.25


def test_gaitlab_joint_centres_give_plug_in_gait_shapes(pig_document, pig):
    for cycle in pig_document.clinical.cycles:
        s = "L" if cycle.side == "left" else "R"
        for channel, label in ANGLES.items():
            ours, reference = np.array(cycle.curves[channel], float), _pig_at(pig, cycle, s + label)
            if channel == "pelvis_tilt_deg":
                assert np.max(np.abs(ours - reference)) < 0.01
            else:
                assert np.corrcoef(ours, reference)[0, 1] > 0.98, (cycle.side, channel)
                assert abs(np.mean(ours - reference)) < 10.0
        if cycle.kinetics:
            for channel, label in MOMENTS.items():
                ours = np.array(cycle.curves[channel], float)
                assert np.corrcoef(ours, _pig_at(pig, cycle, s + label, 0, 1e-3))[0, 1] > 0.96


def test_clinical_signs_and_table(pig_document):
    clinical = pig_document.clinical
    for side in ("left", "right"):
        curves = clinical.sides[side].curves
        mean = {name: np.array(c.mean, float) for name, c in curves.items()}
        assert 1.3 < np.nanmax(mean["ankle_plantarflexor_moment_Nm_kg"][35:65]) < 2.2  # push-off
        assert 50 < np.argmax(mean["ankle_power_W_kg"]) < 65 and np.nanmax(mean["ankle_power_W_kg"]) > 2.5
        assert 60 < np.argmax(mean["knee_flexion_deg"]) < 80 and np.nanmax(mean["knee_flexion_deg"]) > 50
        assert mean["hip_flexion_deg"][0] > 15 and np.nanmin(mean["hip_flexion_deg"][40:60]) < -10
        assert curves["knee_flexion_deg"].n_cycles == 2
        table = {k: v.mean for k, v in clinical.sides[side].spatio_temporal.items()}
        assert table["stance_percent"] + table["swing_percent"] == pytest.approx(100.0)
        assert 55 < table["stance_percent"] < 68 and 15 < table["double_support_percent"] < 30
        assert table["speed_m_s"] == pytest.approx(pig_document.speed_m_s, rel=0.1)
        assert 2 * table["step_length_m"] == pytest.approx(table["stride_length_m"], rel=0.1)
    assert "hip_extensor_moment_Nm_kg" not in clinical.cycles[0].curves  # no plate: no kinetics
    assert clinical.cycles[0].kinetics_note == "no force plate under this stance"
    assert clinical.mass_kg == pytest.approx(74.0)


def test_pooling_cycles_of_several_trials(pig_document):
    as_json = pig_document.model_dump(mode="json")
    again = TrialDocument.model_validate(as_json)
    assert again.clinical == pig_document.clinical
    pooled = pool_clinical([pig_document, as_json])
    left, one = pooled.sides["left"], pig_document.clinical.sides["left"]
    assert pooled.n_trials == 2 and left.n_cycles == 2 * one.n_cycles
    assert {c.trial for c in pooled.cycles} == {pig_document.source.sha256}
    assert left.curves["knee_flexion_deg"].mean == pytest.approx(one.curves["knee_flexion_deg"].mean)
    other = pig_document.clinical.model_copy(update={"mass_kg": 90.0})
    with pytest.raises(GaitlabError, match="different body masses"):
        pool_clinical([pig_document, other])
    with pytest.raises(GaitlabError, match="none of these trials"):
        pool_clinical([{"schema": "gaitlab.trial.v1"}])


def test_no_mass_no_kinetics_and_said_so():
    document = process_trial(real_trial_path("PlugInC3D.c3d"))
    clinical = document.clinical
    assert clinical.mass_kg is None and not any(c.kinetics for c in clinical.cycles)
    assert "no subject height or mass: no moments or powers" in clinical.warnings
    assert all(set(c.curves) == set(ANGLES) for c in clinical.cycles)
    assert "trunk" in clinical.trunk and "assumption" in clinical.trunk


def test_clinical_moments_are_the_documents_inverse_dynamics_with_clinical_signs(pig_document, pig):
    """At the half cycle's frames, the per-side clinical moments (frame by frame, as the C3D export
    writes them) equal the document's own `sagittal.joint_moments_Nm` with Winter's signs and ÷ mass:
    ankle and knee exactly (same recursion, same points); the hip differs only by the leg's own hip
    centre against the thesis's mean hip (measured RMS 0.011–0.036 N·m/kg)."""
    trial = read_trial(pig.path)
    prepared = prepare_trial(trial, static_trial=read_trial(real_trial_path("PiG_Calibration3_FF.c3d")))
    frames, _ = clinical_frames(
        trial, prepared, pig_document.clinical, floor_mm(trial, prepared.gait, prepared.markers)
    )
    document, mass = pig_document, pig_document.clinical.mass_kg
    rows = np.searchsorted(trial.time_s, np.array(document.sagittal.time_s) - 1e-9)
    trail = "right" if document.cycle.lead_side == "left" else "left"
    for role, side in (("lead", document.cycle.lead_side), ("trail", trail)):
        for joint, winter_sign in (("ankle", -1.0), ("knee", 1.0), ("hip", -1.0)):
            ours = frames[f"GL_{side[0].upper()}{joint.capitalize()}Moment"][rows, 0] / 1000.0
            theirs = (
                winter_sign * np.array(document.sagittal.joint_moments_Nm[f"{role}_{joint}"], float) / mass
            )
            known = np.isfinite(ours) & np.isfinite(theirs)
            assert known.sum() > 40
            error = ours[known] - theirs[known]
            if joint == "hip":
                assert np.sqrt(np.mean(error**2)) < 0.05 and np.max(np.abs(error)) < 0.08
            else:
                assert np.max(np.abs(error)) < 1e-6
