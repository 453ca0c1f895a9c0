"""The single-support ladder fitted to Winter's normal data (thesis Table 4.8, Figure 4.29)."""

import math

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models.ladder import build
from gaitlab.pipeline.thesis import normative_ladder as nl
from gaitlab.pipeline.thesis.normative_targets import (
    HAT_SD_DEG,
    heel_rise_time_s,
    normal_targets,
    read_winter_biomac,
)

T = np.round(np.arange(0.0, 0.36 + 1e-9, 0.01), 9)


def test_segment_angles_from_joint_angles_with_hat_vertical():
    flat = 70.0
    t = normal_targets(T, 0.36, flat)
    hip, _ = read_winter_biomac().band("hip_flexion_deg").at(np.array([10.0, 50.0, 60.0, 100.0]))
    knee, _ = read_winter_biomac().band("knee_flexion_deg").at(np.array([10.0, 50.0, 60.0, 100.0]))
    assert np.allclose(t.angles_deg["lead_femur"][[0, -1]], hip[:2])
    assert np.allclose(t.angles_deg["trail_femur"][[0, -1]], hip[2:])
    assert np.allclose(t.angles_deg["lead_tibia"][[0, -1]], hip[:2] - knee[:2])
    assert np.all(t.angles_deg["hat"] == 0.0) and np.all(t.sd_deg["hat"] == HAT_SD_DEG)
    # SDs grow down the chain (root-sum-square of the joint SDs)
    assert np.all(t.sd_deg["lead_femur"] < t.sd_deg["lead_tibia"])
    assert np.all(t.sd_deg["lead_tibia"] < t.sd_deg["lead_foot"])
    # the neutral offset puts Winter's mid-stance foot at the flat angle; it rises late in stance
    mid = T <= 0.36 * 30 / 40
    assert abs(np.mean(t.angles_deg["lead_foot"][mid]) - flat) < 1.0
    assert t.angles_deg["lead_foot"][-1] < flat - 8.0
    assert 0.25 < heel_rise_time_s(t) < 0.36


def _static_winter_moments(name: str, contract_deg: dict) -> dict:
    """Winter-signed joint moments holding the foot-flat chain of `name` still at `contract_deg`."""
    model = build(name)
    stage, _ = nl.build_stage(model, T, normal_targets(T, 0.36, math.degrees(model.extras["foot_flat_rad"])))
    sub = stage.subphases[0]
    n = sub.model.n
    theta = [
        math.radians(contract_deg[s]) - off
        for s, off in zip(sub.model.segment_names, sub.model.angle_offset_rad, strict=True)
    ]
    _, bias = sc.mass_matrix_and_bias(sub.model.chain, theta, [0.0] * n, sc.NUMPY)
    basis = np.array([sc.generalised_forces(list(e), n) for e in np.eye(n)], float).T
    chain_m = np.linalg.solve(basis, np.array(bias, float))  # Q(M) = bias: no acceleration
    return {j: nl.winter_sign(j) * m for j, m in zip(stage.joint_names, chain_m, strict=True)}


def test_moment_sign_convention_matches_winter_statics():
    """Independent check of `_winter_sign` by statics (Winter: extensor / plantarflexor +)."""
    # stance: tibia leaning forward, knee flexed (hip behind the knee), trunk leaning forward
    m = _static_winter_moments("model3.1", {"lead_tibia": -15.0, "lead_femur": 10.0, "hat": -10.0})
    assert m["lead_ankle"] > 20.0  # the body ahead of the ankle: plantarflexors hold it
    assert m["lead_knee"] > 5.0  # the weight behind the knee: extensors hold it
    assert m["lead_hip"] > 5.0  # the trunk ahead of the hip: extensors hold it
    # swing leg hanging forward, straight knee, neutral ankle: hip flexors and dorsiflexors hold it
    flat = math.degrees(build("model5").extras["foot_flat_rad"])
    m = _static_winter_moments(
        "model5",
        {
            "lead_tibia": 0.0,
            "lead_femur": 0.0,
            "hat": 0.0,
            "trail_femur": 20.0,
            "trail_tibia": 20.0,
            "trail_foot": 20.0 + flat,
        },
    )
    assert m["trail_hip"] < -5.0 and m["trail_ankle"] < -0.5


def test_unknown_model_is_a_clear_error():
    with pytest.raises(GaitlabError, match="choose from"):
        nl.fit_normal_model("model2")


def test_ladder_fits_converge_and_rank_like_table_4_8():
    fits = {f.model: f for f in nl.fit_normal_ladder()}
    for fit in fits.values():
        assert fit.success, fit.message
        assert fit.mean()[0] < 2.5  # every model within ~½ SD
        assert max(fit.rms_sd.values()) < 1.0
        assert fit.cost == pytest.approx(sum(fit.rms_sd.values()))
    # Table 4.8: Model 3.1 and Model 5 fit the angles better than Model 4 (foot constrained)
    assert fits["model3.1"].mean()[0] < fits["model4"].mean()[0]
    assert fits["model5"].mean()[0] < fits["model4"].mean()[0]
    # Figure 4.29: mean GRF RMS (an output: GRF is not fitted) falls with complexity, by ever
    # smaller steps ("the extra complexity is resulting in smaller increases in accuracy")
    grf = [fits[m].mean()[2] for m in nl.MODELS]
    assert grf[0] > grf[1] > max(grf[2], grf[3])
    steps = np.abs(np.diff(grf))
    assert steps[0] > steps[1] > steps[2]
    assert grf[3] < 15.0
    assert fits["model4"].heel_rise_s is not None and fits["model3.1"].heel_rise_s is None
    # with the Winter-moment ridge the moments stay within tens of N·m of Winter's
    assert all(f.mean()[1] < 30.0 for f in fits.values())
    assert fits["model5"].mean()[1] < 15.0
    text = "\n".join(nl.format_table_4_8(list(fits.values())))
    assert "3.72" in text and "5.04" in text


def test_thesis_cost_alone_leaves_moments_unidentified():
    """Eq. 4.22 without the moment ridge: angles fit closer, moments run to hundreds of N·m."""
    free = nl.fit_normal_model("model3.1", moment_sd_Nm=None)
    held = nl.fit_normal_model("model3.1")
    assert free.mean()[0] < held.mean()[0]
    assert free.mean()[1] > 3 * held.mean()[1]


def test_ds_model_fits_winter_double_support_angles():
    from gaitlab.pipeline.thesis.normative_ds import THESIS_DS, fit_normal_ds, format_ds

    fit = fit_normal_ds()
    assert fit.success, fit.message
    assert 0.03 < fit.heel_rise_s < 0.09  # lead foot flat inside double support
    assert fit.mean()[0] < 2.0  # Table 5.1: 0.91° on average
    assert set(fit.rms_deg) == set(THESIS_DS["angles"])
    assert fit.mean()[1] < 30.0  # moments near Winter's (ridge)
    assert "Table 5.1" in "\n".join(format_ds(fit))


def test_ds_targets_imply_less_vertical_force_than_winter_measured():
    """Why the DS GRF is poor (docs/fits.md): Winter's angles with a vertical HAT, on the thesis's
    DS chain, accelerate the body's CM downward while Winter's force plates show > 1 BW."""
    from gaitlab.pipeline.thesis.normative_ds import implied_total_grf_percent_bw

    implied, measured = implied_total_grf_percent_bw()
    assert measured.min() > 105.0
    assert implied.mean() < measured.mean() - 20.0
