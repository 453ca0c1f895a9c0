"""`gaitlab simulate`: the contract's fields, reported trouble, one-line errors for bad input."""

import json

import numpy as np
import pytest

from gaitlab.app.cli.main import main

CHAIN = {
    "schema": "gaitlab.simulate.v1",
    "model": "chain",
    "segments": [
        {"name": "leg", "m_kg": 12.0, "d_m": 0.5, "e_m": 0.0, "l_m": 0.95, "I_kgm2": 1.2},
        {"name": "hat", "m_kg": 60.0, "d_m": 0.3, "e_m": 0.0, "l_m": 0.8, "I_kgm2": 12.0},
    ],
    "theta0_deg": [10.0, 0.0],
    "omega0_deg_s": [-80.0, 0.0],
    "duration_s": 0.2,
    "dt_s": 0.001,
    "moments": {"times_s": [0.0, 0.1, 0.2], "nodes_Nm": [[0, 5], [0, 0], [0, -5]]},
}


def simulate(tmp_path, capsys, spec, raw=None):
    path = tmp_path / "spec.json"
    path.write_text(raw if raw is not None else json.dumps(spec))
    out = tmp_path / "out.json"
    code = main(["simulate", str(path), "-o", str(out)])
    captured = capsys.readouterr()
    document = json.loads(out.read_text()) if code == 0 else None
    return code, document, captured.err


def check_contract_fields(document, n_segments):
    k = len(document["time_s"])
    assert document["schema"] == "gaitlab.simulation.v1"
    for key in ("theta_deg", "omega_deg_s", "alpha_deg_s2", "joint_moments_Nm"):
        assert np.shape(document[key]) == (k, n_segments), key
        assert np.all(np.isfinite(document[key]))
    assert len(document["grf_N"]["x"]) == len(document["grf_N"]["y"]) == len(document["energy_J"]) == k
    assert isinstance(document["events"], list)


def test_chain_runs_with_every_contract_field(tmp_path, capsys):
    code, document, err = simulate(tmp_path, capsys, CHAIN)
    assert code == 0, err
    check_contract_fields(document, 2)
    assert document["time_s"][-1] == pytest.approx(0.2)
    assert document["theta_deg"][0] == pytest.approx([10.0, 0.0])
    assert document["joint_moments_Nm"][0] == pytest.approx([0.0, 5.0])


@pytest.mark.parametrize(
    "model, n",
    [("model1", 1), ("model2", 2), ("model3", 3), ("model3.1", 4), ("model4", 4), ("model5", 7), ("ds", 8)],
)
def test_every_ladder_model_runs_by_name(tmp_path, capsys, model, n):
    code, document, err = simulate(
        tmp_path, capsys, {"schema": "gaitlab.simulate.v1", "model": model, "duration_s": 0.05}
    )
    assert code == 0, err
    check_contract_fields(document, n)
    assert document["model"] == model
    assert set(document["segment_angles_deg"]) == set(document["segment_names"])
    if model == "ds":
        assert {"lead", "trail"} <= set(document["grf_N"])
        assert np.allclose(
            np.add(document["grf_N"]["lead"]["y"], document["grf_N"]["trail"]["y"]), document["grf_N"]["y"]
        )


def test_heel_rise_is_an_event_and_phases_are_listed(tmp_path, capsys):
    code, document, err = simulate(tmp_path, capsys, {"schema": "gaitlab.simulate.v1", "model": "model4"})
    assert code == 0, err
    assert document["events"][0]["name"] == "heel_rise"
    assert [p["name"] for p in document["phases"]] == ["foot_flat", "heel_rise"]
    assert document["phases"][0]["end_s"] == pytest.approx(document["events"][0]["time_s"])


def test_a_chain_that_leaves_the_ground_is_reported_not_nan(tmp_path, capsys):
    spec = dict(CHAIN, duration_s=2.0, moments=None)
    spec.pop("moments")
    code, document, err = simulate(tmp_path, capsys, spec)
    assert code == 0, err
    assert document["status"] == "left_ground"
    assert document["events"][-1]["name"] == "left_ground"
    assert document["time_s"][-1] < 2.0
    assert np.all(np.isfinite(document["grf_N"]["y"]))


def bad(spec_changes=None, drop=None):
    spec = json.loads(json.dumps(CHAIN))
    spec.update(spec_changes or {})
    if drop:
        spec.pop(drop)
    return spec


@pytest.mark.parametrize(
    "spec, raw, message",
    [
        (bad({"segments": [dict(CHAIN["segments"][0], m_kg=-1.0), CHAIN["segments"][1]]}), None, "m_kg"),
        (bad({"theta0_deg": [10.0]}), None, "theta0_deg"),
        (None, json.dumps(CHAIN).replace("-80.0", "NaN"), "finite"),
        (bad({"model": "model9"}), None, "unknown model 'model9'"),
        (bad({"dt_s": 0.0}), None, "dt_s"),
        (bad({"dt_s": -0.001}), None, "dt_s"),
        (bad({"moments": {"times_s": [0, 0.1], "nodes_Nm": [[0, 1, 2], [0, 1, 2]]}}), None, "nodes_Nm"),
        (bad({"schema": "gaitlab.simulate.v0"}), None, "schema"),
        (bad(drop="duration_s"), None, "duration_s"),
        (None, "{not json", "not valid JSON"),
        ({"schema": "gaitlab.simulate.v1", "model": "model5", "segments": []}, None, "needs segments named"),
        (
            {"schema": "gaitlab.simulate.v1", "model": "model4", "duration_s": 100.0, "dt_s": 0.0001},
            None,
            "duration_s",
        ),
        (
            {"schema": "gaitlab.simulate.v1", "model": "model4", "duration_s": 50.0, "dt_s": 0.000005},
            None,
            "steps; use between 1 and",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, spec, raw, message):
    code, _, err = simulate(tmp_path, capsys, spec, raw)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitlab: error: ")
    assert message in lines[0]
    assert "Traceback" not in err


def test_missing_spec_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.json")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_stdout_when_no_output_file(tmp_path, capsys):
    path = tmp_path / "spec.json"
    path.write_text(json.dumps({"schema": "gaitlab.simulate.v1", "model": "model1", "duration_s": 0.01}))
    assert main(["simulate", str(path)]) == 0
    assert json.loads(capsys.readouterr().out)["schema"] == "gaitlab.simulation.v1"


def test_fitted_moment_preset_runs_model5_through_single_support(tmp_path, capsys):
    code, document, err = simulate(
        tmp_path, capsys, {"schema": "gaitlab.simulate.v1", "model": "model5", "moments_preset": "fitted"}
    )
    assert code == 0, err
    assert document["status"] == "ok"
    assert document["time_s"][-1] == pytest.approx(0.36)
    assert [e["name"] for e in document["events"]] == ["heel_rise"]
    assert min(document["grf_N"]["y"]) > 0


def test_moment_preset_is_only_for_ladder_models(tmp_path, capsys):
    code, _, err = simulate(tmp_path, capsys, dict(CHAIN, moments_preset="winter"))
    assert code == 2 and "moments_preset" in err


def test_subject_height_mass_and_lengths_build_the_model(tmp_path, capsys):
    spec = {
        "schema": "gaitlab.simulate.v1",
        "model": "model4",
        "height_m": 1.7,
        "mass_kg": 65.0,
        "segment_lengths_m": {"femur": 0.4, "tibia": 0.42},
        "duration_s": 0.02,
    }
    code, _, err = simulate(tmp_path, capsys, spec)
    assert code == 0, err
    spec["segment_lengths_m"] = {"ulna": 0.3}
    code, _, err = simulate(tmp_path, capsys, spec)
    assert code == 2 and "segment_lengths_m" in err


def test_e_m_has_the_thesis_sign(tmp_path, capsys):
    """Eq. 4.2: the CM at d·u + e·(cos θ, sin θ). A pendulum upright (θ = 0) with e = +0.1 m has its
    CM 0.1 m ahead of the pivot (+x), so gravity turns it clockwise: θ̈ = −m g e / (I + m e²)."""
    m, e, inertia, g = 5.0, 0.1, 0.2, 9.81
    spec = {
        "schema": "gaitlab.simulate.v1",
        "model": "chain",
        "segments": [{"name": "rod", "m_kg": m, "d_m": 0.0, "e_m": e, "l_m": 0.5, "I_kgm2": inertia}],
        "theta0_deg": [0.0],
        "omega0_deg_s": [0.0],
        "duration_s": 0.01,
        "dt_s": 0.001,
    }
    code, document, err = simulate(tmp_path, capsys, spec)
    assert code == 0, err
    alpha = np.radians(document["alpha_deg_s2"][0][0])
    assert alpha == pytest.approx(-m * g * e / (inertia + m * e * e), rel=1e-9)
    # and the potential energy is the CM's height: at θ = 90° the CM is at y = e·sin θ = +e
    spec["theta0_deg"] = [90.0]
    code, document, err = simulate(tmp_path, capsys, spec)
    assert document["energy_J"][0] == pytest.approx(m * g * e, rel=1e-9)


def test_table_4_3_as_printed_is_the_built_in_model5(tmp_path, capsys):
    """Model 5 with Table 4.3's segments entered as printed (HAT e_m = +0.337) runs exactly as the
    built-in Model 5 (which is Table 4.3)."""
    names = ["stance_foot", "stance_tibia", "stance_femur", "hat", "swing_femur", "swing_tibia", "swing_foot"]
    table = [
        (1.160, 0.075, 0.0, 0.150, 0.006),
        (3.720, 0.247, 0.0, 0.435, 0.064),
        (8.000, 0.233, 0.0, 0.410, 0.140),
        (54.240, 0.000, 0.337, 0.000, 10.809),
        (8.000, 0.178, 0.0, 0.410, 0.140),
        (3.720, 0.188, 0.0, 0.435, 0.064),
        (1.160, 0.075, 0.0, 0.150, 0.006),
    ]
    base = {"schema": "gaitlab.simulate.v1", "model": "model5", "duration_s": 0.05}
    code, built_in, err = simulate(tmp_path, capsys, base)
    assert code == 0, err
    given = [
        {"name": n, "m_kg": m, "d_m": d, "e_m": e, "l_m": length, "I_kgm2": i}
        for n, (m, d, e, length, i) in zip(names, table, strict=True)
    ]
    code, printed, err = simulate(tmp_path, capsys, {**base, "segments": given})
    assert code == 0, err
    assert printed["theta_deg"] == built_in["theta_deg"] and printed["grf_N"] == built_in["grf_N"]
    given[3]["e_m"] = -0.337  # the old (engine) sign is now another body
    code, flipped, err = simulate(tmp_path, capsys, {**base, "segments": given})
    assert code != 0 or flipped["theta_deg"] != built_in["theta_deg"]
