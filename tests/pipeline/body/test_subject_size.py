"""The subject's height and mass given to processing (`process_trial(subject_height_mm=…,
subject_mass_kg=…)`, `gaitlab.pipeline.body.subject_size`) and the plate-vs-weight check
(`body_weight.grf_mean_vertical_percent_bw`), on the real trials."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.kinetics.foot_grf import G_M_S2
from gaitlab.pipeline.process import process_trial

from data_paths import real_trial_path

WALK_FILE_MASS_KG = 73.4  # walk.c3d's PROCESSING mass


def _values(rows) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in rows], float)


def _plates_percent_of_weight(doc) -> float:
    """Independently of the pipeline: the time average (trapezoid over the window's marker frames)
    of the total vertical GRF in `sagittal`, in % of the document's body weight."""
    sagittal = doc.sagittal
    time_s = np.array(sagittal.time_s)
    total = _values(sagittal.grf_percent_bw.lead.y) + _values(sagittal.grf_percent_bw.trail.y)
    assert np.isfinite(total).all()
    return float(np.sum((total[1:] + total[:-1]) / 2.0 * np.diff(time_s)) / (time_s[-1] - time_s[0]))


@pytest.fixture(scope="module")
def qualisys():
    path = real_trial_path("Qualisys.c3d")
    return process_trial(path), process_trial(path, subject_height_mm=1700.0, subject_mass_kg=63.0)


@pytest.fixture(scope="module")
def walk():
    path = real_trial_path("walk.c3d")
    return process_trial(path), process_trial(path, subject_mass_kg=80.0)


def test_qualisys_with_the_subjects_height_and_mass_has_moments_and_a_hat_cm(qualisys):
    bare, given = qualisys
    assert bare.sagittal.joint_moments_Nm is None and bare.body_weight.source == "single_support_force"
    assert all(p is None for p in bare.sagittal.joint_centres_mm["hat_cm"])
    assert given.body_weight.source == "subject"
    assert given.body_weight.newton == pytest.approx(63.0 * G_M_S2)
    for name, channel in given.sagittal.joint_moments_Nm.items():
        assert np.isfinite(_values(channel)).mean() > 0.9, name
    assert np.isfinite(_values(given.normalised.joint_moments_Nm["lead_ankle"])).all()
    hat = np.array([p for p in given.sagittal.joint_centres_mm["hat_cm"] if p is not None])
    hip = np.array([p for p in given.sagittal.joint_centres_mm["hip"] if p is not None])
    assert len(hat) == len(given.sagittal.time_s)
    # Winter: 0.374 · (H − 0.530 H) = 299 mm above the hip at the hip's x
    assert np.allclose(hat - hip, [0.0, 0.374 * 0.470 * 1700.0], atol=1e-6)
    assert not any("no subject height" in w or "joint moments are null" in w for w in given.warnings)
    assert not any("ignored" in w for w in given.warnings)  # the file has neither


def test_a_subject_mass_that_differs_from_the_files_is_used_with_a_warning(walk):
    bare, heavier = walk
    assert bare.body_weight.source == "trial"
    assert heavier.body_weight.source == "subject"
    assert heavier.body_weight.newton == pytest.approx(80.0 * G_M_S2)
    mismatch = [w for w in heavier.warnings if "ignored" in w]
    assert len(mismatch) == 1 and "80.0 kg" in mismatch[0] and "73.4 kg" in mismatch[0]
    assert "walking trial's file" in mismatch[0] and "8.2 %" in mismatch[0]
    for block in ("sagittal", "normalised"):
        for role in ("lead", "trail"):
            old = _values(getattr(getattr(bare, block).grf_percent_bw, role).y)
            new = _values(getattr(getattr(heavier, block).grf_percent_bw, role).y)
            loaded = np.isfinite(old) & (np.abs(old) > 1.0)
            assert loaded.sum() > 10
            assert np.allclose(new[loaded] / old[loaded], WALK_FILE_MASS_KG / 80.0, rtol=1e-6)
    # the plate-vs-weight figure scales the same way (the forces in N are the same)
    assert heavier.body_weight.grf_mean_vertical_percent_bw == pytest.approx(
        bare.body_weight.grf_mean_vertical_percent_bw * WALK_FILE_MASS_KG / 80.0, rel=1e-6
    )


def test_a_subject_value_within_2_percent_of_the_files_gives_no_warning():
    doc = process_trial(real_trial_path("walk.c3d"), subject_height_mm=1650.0, subject_mass_kg=74.0)
    assert doc.body_weight.source == "subject" and not any("ignored" in w for w in doc.warnings)
    taller = process_trial(real_trial_path("walk.c3d"), subject_height_mm=1750.0)
    notes = [w for w in taller.warnings if "ignored" in w]
    assert len(notes) == 1 and "height 1750.0 mm" in notes[0] and "1639.0 mm" in notes[0]
    assert taller.body_weight.source == "trial"  # the mass still comes from the file


def test_plates_versus_body_weight_walk_reads_113_percent_and_warns(walk):
    bare, _ = walk
    figure = bare.body_weight.grf_mean_vertical_percent_bw
    assert figure == pytest.approx(113.0, abs=1.5)
    assert figure == pytest.approx(_plates_percent_of_weight(bare), abs=1.0)
    warning = next(w for w in bare.warnings if "mean total vertical force" in w)
    for words in (f"{figure:.1f} %", "periodic", "~100 %", "mass", "calibration", "steady"):
        assert words in warning, words


def test_plates_versus_body_weight_pig_reads_97_5_percent_without_a_warning():
    doc = process_trial(
        real_trial_path("PiG_Motion3_FF.c3d"),
        static_path=real_trial_path("PiG_Calibration3_FF.c3d"),
        subject_mass_kg=74.0,
    )
    figure = doc.body_weight.grf_mean_vertical_percent_bw
    assert 97.0 <= figure <= 98.0
    assert figure == pytest.approx(_plates_percent_of_weight(doc), abs=1.0)
    assert not any("mean total vertical force" in w for w in doc.warnings)
    assert not any("ignored" in w for w in doc.warnings)  # 74 kg is the file's too


def test_plates_versus_body_weight_is_null_without_both_feets_grf():
    """walk.c3d without its plates: a body weight (the file's mass) but no GRF, so no figure."""
    import dataclasses

    from gaitlab.pipeline.io.read import read_trial
    from gaitlab.pipeline.process import process_read_trial

    path = real_trial_path("walk.c3d")
    doc = process_read_trial(dataclasses.replace(read_trial(path), plates=(), analog_rate_hz=None), path)
    assert doc.body_weight.source == "trial"
    assert doc.body_weight.grf_mean_vertical_percent_bw is None
    assert not any("mean total vertical force" in w for w in doc.warnings)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"subject_height_mm": 1.7}, "height 1.7 mm (0.0017 m) is not plausible"),
        ({"subject_height_mm": float("nan")}, "height nan mm"),
        ({"subject_mass_kg": 0.0}, "mass 0 kg is not plausible"),
        ({"subject_mass_kg": -63.0}, "mass -63 kg"),
        ({"subject_mass_kg": "heavy"}, "mass 'heavy' is not a number; give it in kg"),
    ],
)
def test_implausible_subject_values_are_user_errors(kwargs, words):
    with pytest.raises(GaitlabError) as error:
        process_trial(real_trial_path("walk.c3d"), **kwargs)
    assert words in str(error.value)
