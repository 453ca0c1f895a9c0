"""Model fits (thesis §4.5, §5.4–5.7, §6.3.8, §6.4, App. A.7–A.8).

Table of contents:
- `fit_subject(subject, *, model="sum", seed=0, progress=None) -> dict`: the service's entry point
  (`gaitlab.subject.v1` in, `gaitlab.fit.v1` out).
- `symbolic_chain`: chain equations of motion generic over the number type (NumPy / CasADi).
- `phase_models`: Model 5 foot-flat / heel-rise and the double-support chain.
- `multiple_shooting`: direct multiple shooting with CasADi + IPOPT (Gauss–Newton Hessian).
- `targets`, `sum_model`, `engine_resim`, `solution`, `report`.
"""
from pipeline.fit.subject_fit import fit_subject

__all__ = ["fit_subject"]
