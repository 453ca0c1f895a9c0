"""Normal reference sets (pipeline/normative/sets.py): readers agree with each other and with physics."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.normative import sets as normative
from tests.conftest import shared_path


def test_the_two_winter_files_agree_on_their_means():
    """Two independent copies (MIT csv, Apache .mat export) of Winter's normal-cadence data."""
    csv_set, mat_set = normative.read_winter_csv(), normative.read_winter_biomac()
    for channel in normative.CHANNELS:
        a, b = csv_set.band(channel), mat_set.band(channel)
        assert a.percent[0] == 0 and a.percent[-1] == 100 and b.percent[-1] == 100
        # the .mat has no 100 % sample (we repeat 0 %): compare 0–98 %
        assert np.allclose(a.mean[:-1], b.mean[:-1], atol=0.06), channel
    assert csv_set.band("knee_flexion_deg").sd is None
    assert np.all(mat_set.band("knee_flexion_deg").sd > 0)


def test_winter_grf_is_physical():
    winter = normative.read_winter_biomac()
    vertical, horizontal = winter.band("grf_y_percent_bw"), winter.band("grf_x_percent_bw")
    stance = vertical.percent < 60
    # the stance-phase mean of vertical GRF over a whole cycle ~ 100 %BW per two feet: one foot's
    # impulse over the cycle averages 50 %BW (the other foot carries the rest)
    impulse_bw = np.trapezoid(vertical.mean, vertical.percent) / 100.0
    assert 45 < impulse_bw < 55
    assert 105 < vertical.mean[stance].max() < 125  # the first peak of the double hump
    assert horizontal.mean[:15].min() < -10  # braking early in stance
    assert horizontal.mean[25:32].max() > 10  # propulsion late in stance
    swing = (vertical.percent > 66) & (vertical.percent < 99)
    assert np.all(vertical.mean[swing] < 1)  # swing: no load


def test_schwartz_speeds_order_like_walking_speed():
    shared_path("data", "normative", "Original- Schwartz2008.xls")
    peaks = [
        normative.read_schwartz2008(speed).band("grf_y_percent_bw").mean.max()
        for speed in ("very-slow", "slow", "free", "fast", "very-fast")
    ]
    assert peaks == sorted(peaks) and 95 < peaks[2] < 120
    free = normative.read_schwartz2008("free")
    assert free.band("knee_flexion_deg").mean.max() == pytest.approx(60, abs=8)  # swing knee flexion
    assert "CC-BY-SA" in free.licence


def test_unknown_set_and_channel_say_what_exists():
    with pytest.raises(GaitlabError, match="winter-biomac"):
        normative.load_normative_set("nope")
    with pytest.raises(GaitlabError, match="knee_flexion_deg"):
        normative.read_winter_csv().band("elbow")


def _segment_angle_deg(distal, proximal):
    return np.degrees(np.arctan2(-(proximal[:, 0] - distal[:, 0]), proximal[:, 1] - distal[:, 1]))


def _unsigned_angle_deg(u, v):
    cosine = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    return np.degrees(np.arccos(np.clip(cosine, -1, 1)))


def test_joint_angles_match_vector_geometry():
    """Knee flexion from segment angles = the angle between thigh and shank vectors (independent)."""
    rng = np.random.default_rng(1)
    k = 51
    hip = np.column_stack([np.linspace(0, 600, k), 900 + 10 * rng.standard_normal(k)])
    knee = hip + np.column_stack([rng.uniform(-150, 150, k), -np.full(k, 420.0)])
    ankle = knee + np.column_stack([rng.uniform(-200, 50, k), -np.full(k, 400.0)])
    met = ankle + np.column_stack([np.full(k, 140.0), -np.full(k, 60.0)])
    hat = hip + np.column_stack([rng.uniform(-30, 30, k), np.full(k, 350.0)])
    angles = {}
    for side in ("lead", "trail"):
        angles[f"{side}_femur"] = _segment_angle_deg(knee, hip)
        angles[f"{side}_tibia"] = _segment_angle_deg(ankle, knee)
        angles[f"{side}_foot"] = _segment_angle_deg(met, ankle)
    angles["hat"] = _segment_angle_deg(hip, hat)
    joints = normative.sagittal_joint_angles_deg(angles, "lead")
    knee_geometric = _unsigned_angle_deg(hip - knee, knee - ankle)
    # the knee flexes when the shank turns clockwise from the thigh: sign from the 2-D cross product
    thigh, shank = hip - knee, knee - ankle
    sign = -np.sign(thigh[:, 0] * shank[:, 1] - thigh[:, 1] * shank[:, 0])
    assert np.allclose(joints["knee_flexion_deg"], sign * knee_geometric, atol=1e-9)
    hip_geometric = _unsigned_angle_deg(hat - hip, hip - knee)
    assert np.allclose(np.abs(joints["hip_flexion_deg"]), hip_geometric, atol=1e-9)
    # foot fixed relative to the vertical here: ankle = −tibia + const, zero-mean offset removed
    assert np.allclose(
        joints["ankle_dorsiflexion_deg"] + angles["lead_tibia"],
        (joints["ankle_dorsiflexion_deg"] + angles["lead_tibia"])[0],
    )


def test_lab_set_from_trials_recovers_its_inputs():
    percent = np.arange(51.0)

    def doc(offset):
        seg = {
            name: (10 + offset) * np.sin(percent / 8 + i)
            for i, name in enumerate(
                ["lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot"]
            )
        }
        grf = {side: {"x": offset + percent, "y": 100 + offset + percent} for side in ("lead", "trail")}
        return {"normalised": {"percent": percent.tolist(), "segment_angles_deg": seg, "grf_percent_bw": grf}}

    lab = normative.normative_set_from_trials([doc(0.0), doc(2.0), {"normalised": None}])
    band = lab.band("grf_y_percent_bw")
    assert band.percent.tolist() == list(np.arange(0.0, 101.0, 2.0))
    assert band.mean[5] == pytest.approx(100 + 1 + 10)  # 10 % of the cycle: lead foot, mean offset 1
    assert band.mean[30] == pytest.approx(100 + 1 + 10)  # 60 %: trailing foot at its half-cycle 10 %
    assert band.sd[5] == pytest.approx(np.std([0, 2], ddof=1))
    with pytest.raises(GaitlabError, match="at least 2"):
        normative.normative_set_from_trials([doc(0.0)])


def test_json_round_trip_and_bad_documents():
    winter = normative.read_winter_biomac()
    back = normative.normative_set_from_json(normative.normative_set_to_json(winter))
    assert back.title == winter.title and back.notes == winter.notes
    for channel in normative.CHANNELS:
        assert np.array_equal(back.band(channel).mean, winter.band(channel).mean)
        assert np.array_equal(back.band(channel).sd, winter.band(channel).sd)
    bad = normative.normative_set_to_json(winter)
    bad["bands"]["knee_flexion_deg"]["mean"] = [1.0, 2.0]
    with pytest.raises(GaitlabError, match="equally long"):
        normative.normative_set_from_json(bad)
    with pytest.raises(GaitlabError, match=r"normal-set\.v1"):
        normative.normative_set_from_json({"schema": "other"})


def test_pinzone_sets_in_gaitlabs_conventions():
    """Pinzone 2014 read from ../shared (CC-BY-SA: not shipped). Its centre one is the same
    population as Schwartz 2008's free speed within a degree (an independent check of the units,
    signs and % cycle of both readers); centre two, another lab, has the same shapes."""
    shared_path("data", "normative", normative.PINZONE_FILE)
    shared_path("data", "normative", "Original- Schwartz2008.xls")
    schwartz = normative.read_schwartz2008("free")
    one, two = normative.load_normative_set("pinzone2014-centre1"), normative.read_pinzone2014("centre2")
    assert set(one.bands) == set(normative.CLINICAL_CHANNELS) | set(normative.CHANNELS[:3])
    assert "CC-BY-SA" in one.licence and one.key == "pinzone2014-centre1"
    tolerance = {"_deg": 1.5, "_moment_Nm_kg": 0.05, "_W_kg": 0.1}
    for channel, band in one.bands.items():
        assert band.percent.tolist() == pytest.approx(np.arange(0, 101, 2.0).tolist())
        assert np.all(band.sd > 0), channel
        theirs = schwartz.band(channel).at(band.percent)[0]
        limit = next(v for k, v in tolerance.items() if channel.endswith(k))
        assert np.sqrt(np.mean((band.mean - theirs) ** 2)) < limit, channel
        assert np.corrcoef(two.band(channel).mean, theirs)[0, 1] > 0.7, channel  # hip power: 0.76
    knee = one.band("knee_flexion_deg")
    assert 55 < knee.mean.max() < 65 and 65 < knee.percent[np.argmax(knee.mean)] < 80  # swing flexion
    ankle = one.band("ankle_power_W_kg")
    assert (
        2 < ankle.mean.max() < 4 and 45 < ankle.percent[np.argmax(ankle.mean)] < 60
    )  # push-off, generation +
    assert one.band("ankle_plantarflexor_moment_Nm_kg").mean.max() > 1.0  # plantarflexor +
    assert one.band("hip_extensor_moment_Nm_kg").mean[1] > 0.3  # extensor + at loading
    with pytest.raises(GaitlabError, match="centre1, centre2"):
        normative.read_pinzone2014("centre3")


def test_a_lab_points_gaitlab_at_its_own_copy(tmp_path, monkeypatch):
    """The files not shipped are found in $GAITLAB_NORMATIVE_DIR; without it (and no ../shared)
    the set is not listed and asking for it says where to put the file."""
    source = shared_path("data", "normative", normative.PINZONE_FILE)
    monkeypatch.setattr(normative, "SHARED_DIR", tmp_path / "no-shared")
    monkeypatch.delenv(normative.NORMATIVE_DIR_ENV, raising=False)
    assert not any(k.startswith("pinzone2014") for k in normative.installed_sets())
    with pytest.raises(GaitlabError, match=normative.NORMATIVE_DIR_ENV):
        normative.load_normative_set("pinzone2014-centre2")
    own = tmp_path / "lab-copy"
    own.mkdir()
    (own / normative.PINZONE_FILE).write_bytes(source.read_bytes())
    monkeypatch.setenv(normative.NORMATIVE_DIR_ENV, str(own))
    assert {"pinzone2014-centre1", "pinzone2014-centre2"} <= set(normative.installed_sets())
    assert normative.load_normative_set("pinzone2014-centre2").band("knee_flexion_deg").mean.max() > 50
