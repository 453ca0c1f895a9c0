"""The synthetic trial itself: geometry, plates and truth are consistent (gaitlab.pipeline.testing.synthetic_trial)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.hip_centres import hip_centres_mm
from gaitlab.pipeline.kinematics.joint_centres import joint_centres_mm
from gaitlab.pipeline.kinematics.markers import resolve_markers
from gaitlab.pipeline.kinematics.pelvis import pelvis_dimensions
from gaitlab.pipeline.testing.synthetic_trial import AXIS_CASES, WalkSpec, make_synthetic_trial


@pytest.fixture(scope="module")
def synthetic():
    return make_synthetic_trial("+y", "-z")


def test_axis_cases_cover_y_up_and_z_up():
    assert {v for v, _ in AXIS_CASES} == {"+z", "+y"} and len(AXIS_CASES) == 8


def test_markers_give_the_true_centres_in_memory(synthetic):
    markers = resolve_markers(synthetic.trial)
    pelvis = pelvis_dimensions(markers)
    assert (pelvis.width_mm, pelvis.depth_mm) == pytest.approx((240.0, 160.0))
    hips = hip_centres_mm(markers, pelvis)
    centres = joint_centres_mm(markers, hips, synthetic.truth.axes)
    for side in ("left", "right"):
        for point in ("hip", "knee", "ankle", "met", "heel", "toe"):
            np.testing.assert_allclose(
                centres.by_side[side][point],
                synthetic.truth.lab_mm[side][point],
                atol=1e-9,
                err_msg=f"{side} {point}",
            )
    assert centres.warnings == ()


def test_segment_lengths_are_rigid(synthetic):
    walk = synthetic.truth.walk_mm["left"]
    thigh = np.linalg.norm((walk["hip"] - walk["knee"])[:, :2], axis=1)
    shank = np.linalg.norm((walk["knee"] - walk["ankle"])[:, :2], axis=1)
    np.testing.assert_allclose(thigh, synthetic.spec.thigh_mm)
    np.testing.assert_allclose(shank, synthetic.spec.shank_mm)


def test_stance_foot_is_still_and_on_the_floor(synthetic):
    truth, t = synthetic.truth, synthetic.truth.time_s
    on = (t >= 0.66) & (t <= 1.30)  # right stance 0.65–1.31 s
    heel = truth.walk_mm["right"]["heel"][on]
    assert np.ptp(heel, axis=0).max() < 1e-9 and heel[0, 1] == pytest.approx(25.0)
    up = truth.lab_mm["right"]["heel"][on] @ truth.axes.vertical_unit - truth.floor_mm
    np.testing.assert_allclose(up, 25.0)


def test_plates_carry_the_known_grf_at_the_foot(synthetic):
    truth = synthetic.truth
    weight = synthetic.spec.mass_kg * 9.81
    for plate in synthetic.trial.plates:
        np.testing.assert_allclose(plate.force_N, -truth.grf_on_body_N[plate.index])
        vertical = truth.grf_on_body_N[plate.index] @ truth.axes.vertical_unit
        assert 1.0 * weight < vertical.max() < 1.1 * weight and vertical.min() >= 0
        # moment about the surface centre is that of the load acting at the COP
        np.testing.assert_allclose(plate.moment_Nmm, np.cross(plate.cop_mm - plate.centre_mm, plate.force_N))
        # surface corners on the floor; ezc3d's plate z (x̂ × (c1 − c4)) points down
        corners = plate.corners_mm
        np.testing.assert_allclose(corners @ truth.axes.vertical_unit, truth.floor_mm)
        z = np.cross(corners[0] - corners[1], corners[0] - corners[3])
        assert z @ truth.axes.vertical_unit < 0
    assert truth.plate_side == {1: "left", 2: "right", 3: "left"}


def test_cop_stays_under_the_loaded_foot(synthetic):
    truth = synthetic.truth
    plate = synthetic.trial.plates[1]  # right foot, 0.65–1.31 s
    loaded = np.linalg.norm(plate.force_N, axis=1) > 50
    heel = truth.lab_mm["right"]["heel"][100] @ truth.axes.progression_unit
    met = truth.lab_mm["right"]["met"][100] @ truth.axes.progression_unit
    cop = plate.cop_mm[loaded] @ truth.axes.progression_unit
    assert min(heel, met) - 1 <= cop.min() and cop.max() <= max(heel, met) + 1


def test_events_and_cycles(synthetic):
    truth = synthetic.truth
    kinds = [(e.side, e.kind, round(e.time_s, 3)) for e in truth.events]
    assert ("right", "foot_contact", 0.65) in kinds and ("left", "toe_off", 0.76) in kinds
    assert ("left", "foot_contact", 1.2) in kinds
    assert truth.cycle["lead_side"] == "right"
    assert (truth.cycle["start_s"], truth.cycle["toe_off_s"], truth.cycle["end_s"]) == pytest.approx(
        (0.65, 0.76, 1.2)
    )
    assert synthetic.trial.events == truth.events


def test_truth_angles_agree_with_the_contract_formula(synthetic):
    from gaitlab.pipeline.kinematics.sagittal import segment_angles_deg

    frames = np.arange(65, 121)
    truth = synthetic.truth
    angles = segment_angles_deg(truth.sagittal_mm(frames, hat_above_hip_mm=500.0))
    for name, value in truth.segment_angles_deg(frames).items():
        np.testing.assert_allclose(angles[name], value, atol=1e-9, err_msg=name)
    assert (angles["lead_tibia"][20:40] < 0).any() and (angles["hat"] == 0).all()


def test_isb_labels_and_sacrum():
    synthetic = make_synthetic_trial("+z", "+y", label_style="isb", pelvis_posterior="sacrum")
    markers = resolve_markers(synthetic.trial)
    assert markers.labels["LKNM"] == "L_FME" and markers.labels["SACR"] == "SACR"
    assert pelvis_dimensions(markers).depth_mm == pytest.approx(160.0)


def test_bad_orientation_and_reach():
    with pytest.raises(GaitlabError, match="horizontal"):
        make_synthetic_trial("+z", "-z")
    with pytest.raises(GaitlabError, match="cannot reach"):
        make_synthetic_trial(spec=WalkSpec(hip_height_mm=1000.0))
    with pytest.raises(GaitlabError, match="label_style"):
        make_synthetic_trial(label_style="vicon")


def test_lab_axes_round_trip(synthetic):
    axes = synthetic.truth.axes
    assert axes == LabAxes("+y", "-z")
