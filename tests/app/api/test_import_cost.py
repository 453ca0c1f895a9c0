"""What the API process imports: it reads fits (the cohort page's statistics are the pipeline's,
`gaitlab.pipeline.fit.cohort`) but never makes one, so CasADi and numba (the fit's and the
dynamics engine's, seconds of imports) stay out of it — and out of each `--api-processes` start."""

from __future__ import annotations

import subprocess
import sys

PROBE = (
    "import sys, gaitlab.app.api.main\n"
    "print(sorted(m for m in ('casadi', 'numba') if m in sys.modules), 'gaitlab.pipeline.fit.cohort' in sys.modules)"
)


def test_the_api_imports_the_cohort_statistics_without_casadi_or_numba():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True)
    assert done.stdout.splitlines()[-1] == "[] True"
