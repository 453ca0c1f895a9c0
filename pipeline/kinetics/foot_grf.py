"""Ground reaction force per foot at the marker frames, and the body weight that scales it.

Each plate contact carries its foot (`Contact.side`), so a foot's GRF at a frame is the sum of the
GRFs of the plates that foot is on then. While another foot shares the plate (`Contact` not clean
from `shared_from_s` on) the force cannot be split between the feet: NaN. A foot that the events say
is on the ground but that no plate contact covers (it stands beside the plates) is unknown too: NaN.
A foot in swing has zero GRF.

Body weight (contract: `grf_percent_bw`): the subject's mass × g (`gaitlab.pipeline.body.subject_size`: the
caller's, else the trial's, else its static trial's); else the mean vertical GRF of the stance foot
in single support — over the single-support phase the vertical GRF averages close to body weight
(its two humps lie ~ 10–20 % above and its valley ~ 20–30 % below), a rough estimate the document
warns about.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.body.subject_size import SubjectSize
from gaitlab.pipeline.gait.contacts import Contact
from gaitlab.pipeline.gait.force_plates import PlateForces

G_M_S2 = 9.81


@dataclass(frozen=True)
class BodyWeight:
    newton: float
    source: str  # "subject" | "trial" | "static" | "single_support_force"


def contact_samples(
    side: str, time_s: np.ndarray, contacts: Iterable[Contact], plates: Iterable[PlateForces]
) -> Iterator[tuple[Contact, PlateForces, np.ndarray, np.ndarray]]:
    """Each contact of foot `side` on a known plate, as (contact, plate, inside, rows): `inside` the
    (n_times,) mask of `time_s` within the contact (to the plate's end when it is still on), `rows`
    the plate's nearest sample for each of those times."""
    by_index = {plate.index: plate for plate in plates}
    for contact in contacts:
        plate = by_index.get(contact.plate)
        if contact.side != side or plate is None:
            continue
        end_s = contact.end_s if contact.end_s is not None else plate.time_s[-1]
        inside = (time_s >= contact.start_s) & (time_s <= end_s)
        rows = np.clip(np.round(time_s[inside] * plate.rate_hz).astype(int), 0, plate.grf_N.shape[0] - 1)
        yield contact, plate, inside, rows


def foot_grf_N(
    side: str,
    time_s: np.ndarray,
    contacts: list[Contact],
    plates: tuple[PlateForces, ...],
    on_ground: np.ndarray,
) -> np.ndarray:
    """(n_times, 3) lab GRF on foot `side` at `time_s` (module docstring); `on_ground`: (n_times,)."""
    total = np.zeros((time_s.size, 3))
    covered = np.zeros(time_s.size, dtype=bool)
    for contact, plate, inside, samples in contact_samples(side, time_s, contacts, plates):
        total[inside] += plate.grf_N[samples]
        covered |= inside
        if contact.shared_from_s is not None:
            total[inside & (time_s >= contact.shared_from_s)] = np.nan
    total[on_ground & ~covered] = np.nan
    return total


def body_weight(size: SubjectSize, stance_vertical_N: np.ndarray) -> BodyWeight | None:
    """Body weight in N: mass × g (source: where the mass came from, `SubjectSize.mass_source`),
    else the mean single-support vertical force; None when neither is known."""
    if size.mass_kg and size.mass_source:
        return BodyWeight(float(size.mass_kg) * G_M_S2, size.mass_source)
    finite = stance_vertical_N[np.isfinite(stance_vertical_N)]
    if finite.size < 3 or finite.mean() <= 0:
        return None
    return BodyWeight(float(finite.mean()), "single_support_force")
