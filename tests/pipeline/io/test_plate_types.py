"""Force-plate types 1 and 4 (C3D User Guide, FORCE_PLATFORM group) made from a real trial's type-2
plates: type 4 = type 2 channels through FORCE_PLATFORM:CAL_MATRIX (here a random invertible 6×6 per
plate; the channels stored are CAL⁻¹·(F, M)), type 1 = Fx Fy Fz, COPx COPy, Tz in plate
coordinates. Both must give the type-2 loads, COP and free moment, and the same contacts."""

from __future__ import annotations

import ezc3d
import numpy as np
import pytest

from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.process import process_trial

from data_paths import real_trial_path

LOADED_N = 50.0


@pytest.fixture(scope="module")
def type2(tmp_path_factory):
    path = tmp_path_factory.mktemp("plates") / "type2.c3d"
    write_c3d(read_trial(real_trial_path("PiG_Motion3_FF.c3d")), path)
    return path


def _rewrite(source, target, plate_type: int) -> None:
    c3d = ezc3d.c3d(str(source))
    group = c3d["parameters"]["FORCE_PLATFORM"]
    channels = np.asarray(group["CHANNEL"]["value"]) - 1
    analogs = c3d["data"]["analogs"]
    n = channels.shape[1]
    calibration = np.stack(
        [np.eye(6) + 0.05 * np.random.default_rng(k).standard_normal((6, 6)) for k in range(n)], axis=2
    )
    for k in range(n):
        rows = channels[:, k]
        if plate_type == 4:
            analogs[0, rows, :] = np.linalg.solve(calibration[:, :, k], analogs[0, rows, :])
        else:  # type 1: COP (plate frame, origin 0) and Tz
            force, moment = analogs[0, rows[:3], :], analogs[0, rows[3:], :]
            loaded = np.abs(force[2]) > 10.0
            fz = np.where(loaded, force[2], 1.0)
            cop_x = np.where(loaded, -moment[1] / fz, 0.0)
            cop_y = np.where(loaded, moment[0] / fz, 0.0)
            analogs[0, rows[3:], :] = [cop_x, cop_y, moment[2] - cop_x * force[1] + cop_y * force[0]]
    c3d["data"]["analogs"] = analogs
    group["TYPE"]["value"] = np.full(n, plate_type)
    if plate_type == 4:
        c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", calibration)
    c3d.write(str(target))


@pytest.mark.parametrize("plate_type", [1, 4])
def test_plate_type_gives_the_type2_loads(type2, tmp_path, plate_type):
    path = tmp_path / f"type{plate_type}.c3d"
    _rewrite(type2, path, plate_type)
    ours, reference = read_trial(path), read_trial(type2)
    for plate, expected in zip(ours.plates, reference.plates, strict=True):
        assert plate.plate_type == plate_type
        loaded = np.abs(expected.force_N[:, 2]) > LOADED_N
        assert np.allclose(plate.force_N, expected.force_N, atol=0.01)
        assert np.allclose(plate.cop_mm[loaded], expected.cop_mm[loaded], atol=0.01)
        assert np.allclose(plate.moment_Nmm[loaded], expected.moment_Nmm[loaded], atol=0.1)
        assert np.allclose(plate.free_moment_Nmm[loaded], expected.free_moment_Nmm[loaded], atol=0.5)
    document, expected_document = process_trial(path), process_trial(type2)
    step = 1.0 / reference.analog_rate_hz
    assert [(c.plate, c.side, c.clean) for c in document.contacts] == [
        (c.plate, c.side, c.clean) for c in expected_document.contacts
    ]
    for contact, expected in zip(document.contacts, expected_document.contacts, strict=True):
        assert contact.start_s == pytest.approx(expected.start_s, abs=step + 1e-9)
    assert document.cycle.start_s == pytest.approx(expected_document.cycle.start_s, abs=step + 1e-9)
