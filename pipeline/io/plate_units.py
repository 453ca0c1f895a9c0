"""Force-plate channels whose ANALOG:UNITS say volts: newtons already, or uncalibrated volts?

    volt_plate_warnings(plates, params, mass_kg) -> warnings

ezc3d turns the stored channels into values through ANALOG:SCALE, GEN_SCALE and OFFSET and, for
type 4, FORCE_PLATFORM:CAL_MATRIX (C3D User Guide, "The FORCE_PLATFORM group"); with a correct
calibration those values are N and N·mm whatever ANALOG:UNITS says. Many exports leave UNITS at
`V` (or `mV`) for channels that are already newtons. The plate-vs-body-weight check decides: a
walking foot loads a plate with 0.8–1.5 body weights (thesis §6.3.7 uses the plate's vertical GRF;
test_force_plates: 1.0–1.45 on walk.c3d), so

- peak vertical |force| between 0.5 and 3 body weights (200–3000 N when the mass is unknown): the
  values are newtons; they are used as such and a warning names the choice;
- a smaller peak: the plate was never loaded, or the channels are uncalibrated volts; the values
  are kept and a warning says that no contact may be found on that plate.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitlab.pipeline.io.text import clean_text
from gaitlab.pipeline.io.trial import PlateRecord

VOLT_UNITS = ("v", "mv")
STANDARD_GRAVITY = 9.80665
PLAUSIBLE_BW = (0.5, 3.0)
PLAUSIBLE_N = (200.0, 3000.0)
FORCE_CHANNELS = {1: 3, 2: 3, 3: 8, 4: 3}  # leading CHANNEL rows that carry forces, by type


def force_channel_units(params: dict[str, dict[str, Any]]) -> dict[int, list[str]]:
    """{plate index: ANALOG:UNITS of its force channels} from FORCE_PLATFORM:CHANNEL and TYPE."""
    group = params.get("FORCE_PLATFORM", {})
    units = [
        clean_text(str(u))
        for u in np.ravel(np.asarray(params.get("ANALOG", {}).get("UNITS", []), dtype=object))
    ]
    types = np.ravel(np.asarray(group.get("TYPE", []), dtype=float))
    channels = np.asarray(group.get("CHANNEL", []), dtype=float)
    found: dict[int, list[str]] = {}
    if channels.ndim != 2:
        return found
    for plate in range(min(len(types), channels.shape[1])):
        rows = FORCE_CHANNELS.get(int(types[plate]), 3)
        indices = [int(c) - 1 for c in channels[:rows, plate]]
        found[plate + 1] = [units[i] for i in indices if 0 <= i < len(units)]
    return found


def volt_plate_warnings(
    plates: tuple[PlateRecord, ...], params: dict[str, dict[str, Any]], mass_kg: float | None
) -> tuple[str, ...]:
    """One warning per plate whose force channels say V/mV (module docstring)."""
    units = force_channel_units(params)
    warnings = []
    for plate in plates:
        said = [u for u in units.get(plate.index, []) if u.lower() in VOLT_UNITS]
        if not said:
            continue
        peak = float(np.nanmax(np.abs(np.asarray(plate.force_N, float)[:, 2]), initial=0.0))
        low, high = _plausible_N(mass_kg)
        if low <= peak <= high:
            warnings.append(
                f"force plate {plate.index}: ANALOG:UNITS says {said[0]} but its scaled "
                f"channels peak at {peak:.0f}, {_weights(peak, mass_kg)}: read as "
                "newtons (the export applied the calibration)"
            )
        else:
            warnings.append(
                f"force plate {plate.index}: ANALOG:UNITS says {said[0]} and its channels "
                f"peak at {peak:.3g} ({_weights(peak, mass_kg)}, not a walking foot's "
                "load): the plate was never loaded or its channels are uncalibrated "
                "volts; no contact may be found on it (re-export the forces in N)"
            )
    return tuple(warnings)


def _plausible_N(mass_kg: float | None) -> tuple[float, float]:
    if mass_kg:
        weight = mass_kg * STANDARD_GRAVITY
        return PLAUSIBLE_BW[0] * weight, PLAUSIBLE_BW[1] * weight
    return PLAUSIBLE_N


def _weights(peak: float, mass_kg: float | None) -> str:
    if mass_kg:
        return f"{peak / (mass_kg * STANDARD_GRAVITY):.2g} body weights"
    return "no body mass in the file: compared with 200–3000 N"
