"""Model fits (thesis §4.5, §5.4–5.7, §6.3.8, §6.4, App. A.7–A.8); user documentation: docs/fits.md.

This package's `__init__` imports nothing: `cohort` and `report` (numpy, scipy) import without
CasADi and numba, which `subject_fit` and the models load — the API process reads fits, it does
not make them.

Table of contents:
- `subject_fit.fit_subject(subject, trials, *, model="sum"|"continuous", seed=0, progress=None,
  settings=None) -> FitDocument`: the entry point (a `Subject` and its processed `TrialDocument`s
  in, `gaitlab.fit.v1` out; a user-fixable problem is a GaitlabError, a bug propagates).
- `gaitlab.pipeline.testing.model_trial`: trials simulated from the fit's own models, for the
  end-to-end recovery test.
- the chain equations of motion are the engine's, written once over floats or CasADi symbols
  (`gaitlab.pipeline.dynamics.symbolic_chain`).
- `phase_models`: Model 5 foot flat / heel rise, DS heel rocker and DS foot flat chains.
- `multiple_shooting`: direct multiple shooting, CasADi + IPOPT with a Gauss–Newton Hessian.
- `targets`, `sum_model`, `continuous_model`: what is fitted, to what (experimental moments: the
  trial document's own inverse dynamics, `gaitlab.pipeline.kinetics.window_moments`).
- `engine_resim`, `solution`: re-simulation through the dynamics engine; `resimulate(solution, mass_kg)`.
- `report`, `cohort`: per-fit numbers, Tables 6.1–6.5 across subjects (the figures:
  `gaitlab.pipeline.testing.plots`).
"""
