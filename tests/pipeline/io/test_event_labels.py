"""The one table of gait-event labels (C3D EVENT and Nexus CSV Events)."""

from __future__ import annotations

import pytest

from gaitlab.pipeline.io.event_labels import file_event


@pytest.mark.parametrize(
    "label, context, expected",
    [
        ("Foot Strike", "Left", ("left", "foot_contact")),  # Nexus / Plug-in Gait
        ("Foot Off", "Right", ("right", "toe_off")),
        ("LHS", "", ("left", "foot_contact")),  # Visual3D / QTM
        ("RTO", "General", ("right", "toe_off")),
        ("RHS", "Right", ("right", "foot_contact")),
        ("Left Foot Strike", "", ("left", "foot_contact")),
        ("Right Heel Strike", "", ("right", "foot_contact")),
        ("R_FO", "", ("right", "toe_off")),
        ("L-FS", "", ("left", "foot_contact")),
        ("LON", "", ("left", "foot_contact")),
        ("ROFF", "", ("right", "toe_off")),
        ("Initial Contact", "R", ("right", "foot_contact")),  # Cortex / BTS
        ("Toe Off", "left", ("left", "toe_off")),
        ("Subject:Foot Contact", "Right", ("right", "foot_contact")),
    ],
)
def test_known_labels(label, context, expected):
    assert file_event(label, context) == expected


@pytest.mark.parametrize(
    "label, context",
    [
        ("Foot Strike", "General"),  # no side
        ("Event", "Left"),  # not a gait event
        ("LHS", "Right"),  # the label's side contradicts the context
        ("", ""),
        ("Heel", "Left"),
    ],
)
def test_unusable_labels(label, context):
    assert file_event(label, context) is None
