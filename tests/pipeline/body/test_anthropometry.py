"""Winter's table and segment parameters (gaitlab.pipeline.body.anthropometry, thesis Table A.1)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.body.anthropometry import (
    HEIGHT_FRACTIONS,
    WINTER,
    default_lengths_m,
    hat_cm_above_hip_mm,
    lengths_from_static,
    segment_parameters,
)
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.joint_centres import JointCentres


def test_table_a1_values():
    assert (
        WINTER["foot"].mass_fraction,
        WINTER["shank"].mass_fraction,
        WINTER["thigh"].mass_fraction,
        WINTER["hat"].mass_fraction,
    ) == (0.0145, 0.0465, 0.100, 0.678)
    assert (WINTER["hat"].cm_from_proximal, WINTER["hat"].cm_from_distal, WINTER["hat"].rg_cm) == (
        0.626,
        0.374,
        0.496,
    )


def test_whole_body_mass_adds_up():
    legs = 2 * (WINTER["foot"].mass_fraction + WINTER["shank"].mass_fraction + WINTER["thigh"].mass_fraction)
    assert legs + WINTER["hat"].mass_fraction == pytest.approx(1.0)
    assert WINTER["foot"].mass_fraction + WINTER["shank"].mass_fraction == pytest.approx(
        WINTER["foot_and_shank"].mass_fraction
    )
    assert WINTER["foot_and_shank"].mass_fraction + WINTER["thigh"].mass_fraction == pytest.approx(
        WINTER["total_leg"].mass_fraction
    )


@pytest.mark.parametrize("row", [r for r in WINTER if r != "total_leg"])
def test_parallel_axis_identity(row):
    """Rg_end² = Rg_cm² + CM_end² (formulas.md §3; Total leg is inconsistent in the source itself)."""
    r = WINTER[row]
    assert r.rg_proximal == pytest.approx(np.hypot(r.rg_cm, r.cm_from_proximal), abs=0.0015)
    assert r.rg_distal == pytest.approx(np.hypot(r.rg_cm, r.cm_from_distal), abs=0.0015)
    assert r.cm_from_proximal + r.cm_from_distal == pytest.approx(1.0)


def test_thesis_table_4_3_is_reproduced():
    """Thesis Table 4.3 (Model 5, H 1.8 m, M 80 kg): m, d, I of foot, tibia, femur and HAT."""
    segments = segment_parameters(1.8, 80.0, {"foot": 0.15, "tibia": 0.435, "femur": 0.41, "hat": 0.9})
    expected = {
        "foot": (1.160, 0.075, 0.006),
        "tibia": (3.720, 0.247, 0.064),
        "femur": (8.000, 0.233, 0.140),
        "hat": (54.240, 0.337, 10.809),
    }
    for name, (m, d, inertia) in expected.items():
        seg = segments[name]
        assert seg.m_kg == pytest.approx(m, abs=5e-4), name
        assert seg.d_m == pytest.approx(d, abs=1e-3), name  # 0.567·0.41 = 0.2325: printed 0.233
        assert seg.I_kgm2 == pytest.approx(inertia, abs=6e-4), name


def test_thesis_table_3_1_hat():
    """Table 3.1: HAT l = 0.85 m (H − 0.530H), d = 0.32 m; I 18.53 is about the hip (parallel axis)."""
    hat = segment_parameters(1.8, 80.0)["hat"]
    assert hat.l_m == pytest.approx(0.846) and round(hat.d_m, 2) == 0.32
    assert 67.12 * (hat.d_m**2 + (0.496 * hat.l_m) ** 2) * (0.678 / 0.678) == pytest.approx(18.53, abs=0.02)


def test_inertia_about_the_ends_matches_winter():
    """I_cm + m d² = m (Rg_end · l)²: the table's end radii from our CM inertia (parallel axis)."""
    for name, row in (("tibia", WINTER["shank"]), ("femur", WINTER["thigh"])):
        seg = segment_parameters(1.75, 70.0)[name]
        about_distal = seg.I_kgm2 + seg.m_kg * seg.d_m**2
        assert about_distal == pytest.approx(seg.m_kg * (row.rg_distal * seg.l_m) ** 2, rel=0.005)


def test_default_lengths_are_height_fractions():
    lengths = default_lengths_m(1.75)
    assert lengths["femur"] == pytest.approx(0.245 * 1.75) and lengths["tibia"] == pytest.approx(0.246 * 1.75)
    assert lengths["hat"] == pytest.approx((1 - HEIGHT_FRACTIONS["hip_height"]) * 1.75)
    assert 0.14 < default_lengths_m(1.8)["foot"] < 0.16  # thesis used 0.150 m


def test_hat_cm_above_hip():
    assert hat_cm_above_hip_mm(1800.0) == pytest.approx(0.374 * 0.47 * 1800.0)
    assert hat_cm_above_hip_mm(1800.0, hip_height_mm=900.0) == pytest.approx(336.6)  # Table 4.3 d
    with pytest.raises(GaitlabError, match="implausible"):
        hat_cm_above_hip_mm(1800.0, hip_height_mm=100.0)


def test_bad_inputs():
    with pytest.raises(GaitlabError, match="metres"):
        segment_parameters(1750.0, 70.0)
    with pytest.raises(GaitlabError, match="mass kg must be a positive"):
        segment_parameters(1.75, -3.0)
    with pytest.raises(GaitlabError, match="unknown segment length"):
        segment_parameters(1.75, 70.0, {"shin": 0.4})
    segment_parameters(1.75, 70.0, {"toe": 0.05, "hip_height": 0.9})  # accepted, unused
    assert segment_parameters(1.75, 70.0, {"shank": 0.4, "thigh": 0.42})["tibia"].l_m == 0.4


def test_lengths_from_static_joint_centres():
    n = 5

    def leg(ml):
        base = np.tile([0.0, ml, 0.0], (n, 1))
        return {
            "hip": base + [0, 0, 950.0],
            "knee": base + [30, 0, 520.0],
            "ankle": base + [0, 0, 90.0],
            "met": base + [140, 25, 40.0],
            "heel": base,
            "toe": base,
        }  # MT1 25 mm medial: not counted

    centres = JointCentres(by_side={"left": leg(90.0), "right": leg(-90.0)})
    lengths = lengths_from_static(centres, LabAxes("+z", "+x"), floor_mm=10.0, height_mm=1800.0)
    assert lengths["femur"] == pytest.approx(np.hypot(30, 430) / 1000)
    assert lengths["tibia"] == pytest.approx(np.hypot(30, 430) / 1000)
    assert lengths["foot"] == pytest.approx(np.hypot(140, 50) / 1000)
    assert lengths["hip_height"] == pytest.approx(0.94)
    assert lengths["hat"] == pytest.approx(0.86)
    segments = segment_parameters(1.8, 80.0, lengths)
    assert segments["hat"].l_m == pytest.approx(0.86)


def test_lengths_from_the_real_static_trial():
    """PiG_Calibration3_FF (1760 mm, 74 kg): the subject faces +x standing, walks along +y later."""
    from gaitlab.pipeline.kinematics.hip_centres import hip_centres_mm
    from gaitlab.pipeline.kinematics.joint_centres import joint_centres_mm
    from gaitlab.pipeline.kinematics.markers import resolve_markers
    from gaitlab.pipeline.kinematics.pelvis import facing_axes, pelvis_dimensions
    from gaitlab.pipeline.kinematics.sagittal import floor_height_mm
    from tests.conftest import real_trial_path

    from kin_helpers import read_real

    trial = read_real(str(real_trial_path("PiG_Calibration3_FF.c3d")))
    markers = resolve_markers(trial)
    axes = facing_axes(markers, "+z")
    assert axes == LabAxes("+z", "+x")
    centres = joint_centres_mm(markers, hip_centres_mm(markers, pelvis_dimensions(markers)), axes)
    floor = floor_height_mm(trial, axes, markers).height_mm
    lengths = lengths_from_static(centres, axes, floor, height_mm=trial.subject.height_mm)
    height_m = trial.subject.height_mm / 1000
    assert 0.21 * height_m < lengths["femur"] < 0.27 * height_m  # Winter 0.245H
    assert 0.22 * height_m < lengths["tibia"] < 0.27 * height_m  # Winter 0.246H
    assert 0.12 < lengths["foot"] < 0.21  # lateral malleolus → TOE
    assert 0.47 * height_m < lengths["hip_height"] < 0.53 * height_m  # HJC sits below the GT
    assert lengths["hat"] == pytest.approx(height_m - lengths["hip_height"])
