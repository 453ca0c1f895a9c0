"""gaitlab's science: trials, force plates, events, joint centres, kinematics, anthropometry,
dynamics, models, fits and reports.

Plain functions and small frozen dataclasses over NumPy arrays. Nothing here imports `app`, a web
framework or a database; it runs the same in a notebook, a worker process or a test.
"""

from gaitlab.pipeline.errors import GaitlabError

__all__ = ["GaitlabError"]
