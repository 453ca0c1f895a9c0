"""The thesis's model ladder as a TABLE (name → builder + phase sequence), not a class per model.

    name        chain (from the ground)                                  phases             thesis
    model1      pendulum (leg + body point at the hip)                    single_support     §3.3, Table 3.1
    model2      leg, HAT held upright by the hip moment                   single_support     §3.3, Table 3.1
    model3      shank_foot, thigh, hat                                    single_support     §4.4.1, Table 4.1
    model3.1    stance foot (held, unlimited), tibia, femur, hat          single_support     §4.6.1, Table 4.4
    model4      stance foot, tibia, femur, hat                            foot_flat → heel_rise  §4.4.2, Table 4.2
    model5      model4 + zero-length HAT + swing femur, tibia, foot       foot_flat → heel_rise  §4.4.3, Table 4.3
    ds          lead foot (heel), lead tibia, femur, hat, trail femur,    ds1 → ds2 → ds3    §5.3
                tibia, foot, massless trail toe (closed chain, 7 DOF)

`gaitlab.pipeline.models.ladder.build(name, segments=None, *, height_m=None, mass_kg=None, lengths_m=None)`
builds one; `gaitlab.pipeline.models.ladder.simulate_model(model, …)` runs its phases in sequence on the
engine (`gaitlab.pipeline.dynamics.phases.simulate_phases`).
Moment nodes: `reference_moments.reference_moment_nodes` (Winter's, the thesis's starting values) and
`plausible_moments.plausible_moment_nodes` (a stored offline fit that carries Models 3–5 through
single support). Chapter 3 reproduced: `python -m gaitlab.pipeline.thesis.chapter3`.
"""

from __future__ import annotations

from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.ladder import LADDER, ModelSpec, build, model_names

__all__ = ["LADDER", "LadderModel", "ModelSpec", "build", "model_names"]
