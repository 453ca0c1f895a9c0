"""C3D → Nexus CSV → Trial on every real file: same labels, markers, plates, events and rates."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.io.nexus_csv import write_nexus_csv
from gaitlab.pipeline.io.read import read_trial

from data_paths import real_trial_path

REAL_FILES = ("walk.c3d", "PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d")


def _assert_same_plates(original, again, *, atol_length=0.0, atol_moment=0.0):
    assert [p.index for p in again.plates] == [p.index for p in original.plates]
    for before, after in zip(original.plates, again.plates, strict=True):
        assert np.allclose(after.force_N, before.force_N, atol=1e-9, equal_nan=True)
        assert np.allclose(after.moment_Nmm, before.moment_Nmm, atol=atol_moment, rtol=0, equal_nan=True)
        assert np.allclose(after.cop_mm, before.cop_mm, atol=atol_length, rtol=0, equal_nan=True)


@pytest.mark.parametrize("name", REAL_FILES)
def test_c3d_to_csv_to_trial_is_exact(tmp_path, name):
    original = read_trial(real_trial_path(name))
    path = tmp_path / "trial.csv"
    write_nexus_csv(original, path, subject="")
    again = read_trial(path)
    assert again.source_format == "vicon-csv"
    assert again.marker_labels == original.marker_labels
    assert np.array_equal(again.markers_mm, original.markers_mm, equal_nan=True)  # repr is exact
    assert again.marker_rate_hz == original.marker_rate_hz
    assert again.analog_rate_hz == (original.analog_rate_hz if original.plates else None)
    assert again.events == original.events
    _assert_same_plates(original, again)


def test_default_subject_prefix_is_added_once(tmp_path):
    original = read_trial(real_trial_path("PiG_Calibration3_FF.c3d"))
    path = tmp_path / "trial.csv"
    write_nexus_csv(original, path)
    labels = read_trial(path).marker_labels
    assert labels == tuple(f"Subject:{label}" for label in original.marker_labels)
    write_nexus_csv(read_trial(path), path, subject="Other")  # already prefixed: kept
    assert read_trial(path).marker_labels == labels


def test_metres_in_the_csv_come_back_in_mm(tmp_path):
    original = read_trial(real_trial_path("walk.c3d"))
    path = tmp_path / "metres.csv"
    write_nexus_csv(original, path, subject="", length_unit="m")
    assert "\n,,m,m,m" in path.read_text()
    again = read_trial(path)
    assert np.allclose(again.markers_mm, original.markers_mm, atol=1e-9, rtol=0, equal_nan=True)
    _assert_same_plates(original, again, atol_length=1e-9, atol_moment=1e-7)


def test_gaps_survive_as_empty_fields(tmp_path):
    original = read_trial(real_trial_path("PiG_Motion3_FF.c3d"))
    assert np.isnan(original.markers_mm).any()
    path = tmp_path / "gaps.csv"
    write_nexus_csv(original, path, subject="")
    assert ",,," in path.read_text()
    assert np.array_equal(np.isnan(read_trial(path).markers_mm), np.isnan(original.markers_mm))


def test_repeated_labels_stay_separate_markers(tmp_path):
    """A medial marker may repeat the lateral label (only the description differs, see Qualisys)."""
    original = read_trial(real_trial_path("PiG_Calibration3_FF.c3d"))
    labels = list(original.marker_labels)
    labels[1] = labels[0]
    twin = type(original)(**{**original.__dict__, "marker_labels": tuple(labels)})
    path = tmp_path / "twins.csv"
    write_nexus_csv(twin, path, subject="")
    again = read_trial(path)
    assert again.marker_labels == tuple(labels)
    assert np.array_equal(again.markers_mm, original.markers_mm, equal_nan=True)


def _random_trials():
    from hypothesis import strategies as st

    from gaitlab.pipeline.io.trial import FileEvent, PlateRecord, Trial

    value = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=64), st.just(np.nan))
    label = st.text('ABCXYZ_:," 019', min_size=1, max_size=8).filter(lambda s: s.strip() == s != "")

    @st.composite
    def trials(draw):
        n_frames, n_markers = draw(st.integers(1, 6)), draw(st.integers(1, 4))
        ratio, n_plates = draw(st.integers(1, 3)), draw(st.integers(0, 2))

        def grid(n):
            return np.array(draw(st.lists(value, min_size=n * 3, max_size=n * 3))).reshape(n, 3)

        markers = np.stack([grid(n_markers) for _ in range(n_frames)])
        plates = tuple(
            PlateRecord(
                index=k + 1,
                force_N=grid(n_frames * ratio),
                moment_Nmm=grid(n_frames * ratio),
                cop_mm=grid(n_frames * ratio),
                free_moment_Nmm=np.full((n_frames * ratio, 3), np.nan),
                corners_mm=None,
                centre_mm=None,
            )
            for k in range(n_plates)
        )
        events = tuple(
            FileEvent(
                draw(st.sampled_from(["left", "right"])),
                draw(st.sampled_from(["foot_contact", "toe_off"])),
                draw(st.floats(0, 10)),
            )
            for _ in range(draw(st.integers(0, 3)))
        )
        return Trial(
            source_format="vicon-csv",
            marker_rate_hz=draw(st.sampled_from([50.0, 100.0])),
            marker_labels=tuple(draw(label) for _ in range(n_markers)),
            marker_descriptions=("",) * n_markers,
            markers_mm=markers,
            analog_rate_hz=None,
            plates=plates,
            events=tuple(sorted(events, key=lambda e: e.time_s)),
        )

    return trials()


def test_any_trial_survives_csv_exactly(tmp_path_factory):
    """Property: write_nexus_csv → read_nexus_csv is the identity (labels, floats, NaN gaps)."""
    from hypothesis import given, settings

    from gaitlab.pipeline.io.nexus_csv import read_nexus_csv

    @settings(max_examples=40, deadline=None)
    @given(_random_trials())
    def check(trial):
        if trial.plates:
            trial = type(trial)(
                **{
                    **trial.__dict__,
                    "analog_rate_hz": trial.marker_rate_hz * len(trial.plates[0].force_N) / trial.n_frames,
                }
            )
        path = tmp_path_factory.mktemp("prop") / "t.csv"
        write_nexus_csv(trial, path, subject="")
        again = read_nexus_csv(path)
        assert again.marker_labels == trial.marker_labels
        assert np.array_equal(again.markers_mm, trial.markers_mm, equal_nan=True)
        assert again.events == trial.events
        for before, after in zip(trial.plates, again.plates, strict=True):
            for key in ("force_N", "moment_Nmm", "cop_mm"):
                assert np.array_equal(getattr(after, key), getattr(before, key), equal_nan=True)

    check()
