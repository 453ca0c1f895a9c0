"""The ladder table: every model builds, reproduces the thesis tables and fails clearly."""

import math

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.dynamics.phases import check_phases
from gaitlab.pipeline.dynamics.simulation import Status
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models import LADDER
from gaitlab.pipeline.models.ladder import build, simulate_model

THESIS_TABLE_4_3 = [  # m, d, e (thesis sign), l, I
    (1.160, 0.075, 0.0, 0.150, 0.006),
    (3.720, 0.247, 0.0, 0.435, 0.064),
    (8.000, 0.233, 0.0, 0.410, 0.140),
    (54.240, 0.000, 0.337, 0.000, 10.809),
    (8.000, 0.178, 0.0, 0.410, 0.140),
    (3.720, 0.188, 0.0, 0.435, 0.064),
    (1.160, 0.075, 0.0, 0.150, 0.006),
]


@pytest.mark.parametrize("name", list(LADDER))
def test_every_model_builds_with_consistent_shapes(name):
    model = build(name)
    n = model.n
    assert len(model.joint_names) == len(model.free_moments) == len(model.angle_offset_rad) == n
    assert len(model.initial_theta_rad) == len(model.initial_omega_rad_s) == n
    assert check_phases(model.chain, model.phases) == model.phases  # the engine accepts them
    assert all(0 <= h.segment < n for p in model.phases for h in p.holds)
    assert not model.free_moments[0]  # the ground pivot carries no actuated moment


def test_model5_is_table_4_3_with_the_engine_sign_of_e():
    chain = build("model5").chain
    for segment, (m, d, e, l_m, inertia) in zip(chain.segments, THESIS_TABLE_4_3, strict=True):
        assert (segment.m_kg, segment.d_m, -segment.e_m, segment.l_m, segment.I_kgm2) == pytest.approx(
            (m, d, e, l_m, inertia)
        )


def test_model5_hat_cm_sits_above_the_hip_and_contract_angles_are_anatomical():
    model = build("model5")
    theta = np.array(model.initial_theta_rad)
    joints = kin.joint_positions_m(model.chain, theta)[0]
    cm = kin.cm_positions_m(model.chain, theta)[0]
    hip = joints[3]
    assert cm[3] - hip == pytest.approx([0.0, 0.337], abs=1e-12)
    contract = np.degrees(model.contract_angles_rad(theta))
    assert contract[3] == pytest.approx(0.0, abs=1e-9)  # upright HAT
    assert contract[4] == pytest.approx(-4.25, abs=1e-9)  # swing femur = Winter hip angle at 62 %
    knee = joints[5]  # swing knee behind the hip: negative
    assert math.degrees(math.atan2(-(hip[0] - knee[0]), hip[1] - knee[1])) == pytest.approx(contract[4])


def test_model1_collapses_table_3_1_by_eqs_3_2_to_3_4():
    seg = build("model1").chain.segments[0]
    m1, d1, l1, i1, m2 = 12.88, 0.53, 0.95, 1.25, 67.12
    d_t = (m1 * d1 + m2 * l1) / (m1 + m2)
    assert seg.m_kg == pytest.approx(80.0)
    assert seg.d_m == pytest.approx(d_t)
    assert seg.I_kgm2 == pytest.approx(i1 + m1 * (d_t - d1) ** 2 + m2 * (l1 - d_t) ** 2)


def test_winter_build_for_the_thesis_subject_is_close_to_the_tables():
    ours = build("model4", height_m=1.80, mass_kg=80.0).chain.segments
    table = build("model4").chain.segments
    for a, b in zip(ours, table, strict=True):
        assert a.m_kg == pytest.approx(b.m_kg, rel=1e-3)
        assert a.l_m == pytest.approx(b.l_m, rel=0.10)  # Winter 0.245H/0.246H vs 0.41/0.435 m
        assert a.I_kgm2 == pytest.approx(b.I_kgm2, rel=0.25)


def test_bad_names_and_subjects_are_clear_errors():
    with pytest.raises(GaitlabError, match=r"unknown model 'model9'.*model1"):
        build("model9")
    with pytest.raises(GaitlabError, match="missing hat"):
        build("model2", {"leg": build("model2").chain.segments[0]})
    with pytest.raises(GaitlabError, match="height_m"):
        build("model3", height_m=-1.0, mass_kg=70.0)


def test_measured_lengths_reach_every_model():
    lengths = {"femur": 0.40, "tibia": 0.42, "foot": 0.14, "hat": 0.80}
    model5 = build("model5", height_m=1.70, mass_kg=65.0, lengths_m=lengths)
    by_name = {s.name: s for s in model5.chain.segments}
    assert by_name["stance_femur"].l_m == by_name["swing_femur"].l_m == 0.40
    assert by_name["swing_tibia"].d_m == pytest.approx(0.42 * 0.433)  # from the knee
    assert -by_name["hat"].e_m == pytest.approx(0.374 * 0.80)
    assert sum(s.m_kg for s in model5.chain.segments) == pytest.approx(65.0)  # 2 × 0.161 + 0.678
    leg = build("model2", height_m=1.70, mass_kg=65.0, lengths_m=lengths).chain.segments[0]
    assert leg.l_m == pytest.approx(0.40 + 0.42 + 0.039 * 1.70)
    with pytest.raises(GaitlabError, match="height_m"):
        build("model4", lengths_m=lengths)


def test_every_model_runs_from_a_winter_subject():
    for name in LADDER:
        sim = simulate_model(build(name, height_m=1.62, mass_kg=56.7), duration_s=0.03)
        assert sim.status in (Status.COMPLETED, Status.LEFT_GROUND) and np.all(np.isfinite(sim.theta_rad))
