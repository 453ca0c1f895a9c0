"""The fit benchmark's baseline: another checkout of gaitlab fitting the same subject, side by side.

`BaselineFitter(checkout)` starts one Python process in that checkout (its own import names: the
old layout `pipeline.fit`, or `gaitlab.pipeline.fit` through a folder of links, `import_path`) and
asks it for one fit at a time, so that its fits interleave with this checkout's in the same run and
share the machine's load. Either API: the old `fit_subject(subject_dict, model=...)` (it processes
the files itself) or `fit_subject(subject, trials)` on `TrialDocument`s (the server processes the
subject's trials first, inside the timed call, as this checkout's own benchmark fit does). Each
answer is (wall s, least-squares cost, Table 6.1 summary) measured inside the baseline process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from gaitlab.pipeline.errors import GaitlabError

_SERVER = r"""
import inspect, json, os, sys, time
if os.environ["GAITLAB_BASELINE_LAYOUT"] == "old":
    from pipeline.fit import fit_subject
    import pipeline as package
else:
    import gaitlab.pipeline as package
    from gaitlab.pipeline.fit.subject_fit import fit_subject
    from gaitlab.pipeline.documents.fit import subject_document
    from gaitlab.pipeline.process_subject import process_subject
if not os.path.realpath(package.__file__).startswith(os.environ["GAITLAB_BASELINE_FOLDER"] + os.sep):
    sys.exit(f"the baseline imported {package.__file__}, not the baseline checkout")
documents = "trials" in inspect.signature(fit_subject).parameters  # fit_subject(subject, trials)
for line in sys.stdin:
    request = json.loads(line)
    t0 = time.perf_counter()
    if documents:  # the trials processed first (the benchmark's own fit does the same, timed)
        subject = subject_document(request["subject"])
        doc = fit_subject(subject, process_subject(subject), model=request["model"])
        doc = doc.model_dump(by_alias=True, mode="json")
    else:  # the old dict API: fit_subject(subject_dict, model=...) processes the files itself
        doc = fit_subject(request["subject"], model=request["model"])
    wall = time.perf_counter() - t0
    print(json.dumps({"wall_s": wall, "cost": doc["cost"]["objective_least_squares"],
                      "summary": doc["summary"]}), flush=True)
"""


def import_path(folder: Path) -> tuple[str, str]:
    """(layout, PYTHONPATH) that makes a Python import the checkout `folder`'s own code: the old
    layout imports `pipeline.*` from the folder itself; the installed layout (`gaitlab.pipeline`,
    pyproject package-dir) gets a folder of its own holding gaitlab/pipeline and gaitlab/app as links
    to the checkout's folders, which comes before this checkout's editable install."""
    if "gaitlab.pipeline" not in (folder / "pipeline" / "fit" / "__init__.py").read_text(encoding="utf-8"):
        return "old", str(folder)
    shim = Path(tempfile.mkdtemp(prefix="gaitlab-baseline-")) / "gaitlab"
    shim.mkdir()
    for name in ("pipeline", "app"):
        (shim / name).symlink_to(folder / name, target_is_directory=True)
    return "installed", str(shim.parent)


class BaselineFitter:
    """One long-lived process fitting in the checkout `folder` (see the module docstring)."""

    def __init__(self, folder: Path) -> None:
        if not (folder / "pipeline" / "fit").is_dir():
            raise GaitlabError(
                f"the baseline checkout {folder} has no pipeline/fit; point "
                "GAITLAB_BENCH_BASELINE at a gaitlab checkout"
            )
        layout, path = import_path(folder)
        env = {
            **os.environ,
            "PYTHONPATH": path,
            "GAITLAB_BASELINE_LAYOUT": layout,
            "GAITLAB_BASELINE_FOLDER": os.path.realpath(folder),
        }
        self.process = subprocess.Popen(
            [sys.executable, "-c", _SERVER],
            cwd=folder,
            env=env,
            text=True,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )

    def fit(self, subject: dict[str, Any], model: str) -> dict[str, Any]:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(json.dumps({"subject": subject, "model": model}) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"the baseline fitter exited (code {self.process.wait()})")
        return json.loads(line)

    def close(self) -> None:
        if self.process.stdin is not None:
            self.process.stdin.close()
        self.process.wait(timeout=30)


def baseline_folder() -> Path | None:
    """The checkout named by GAITLAB_BENCH_BASELINE (today's code before a change), or None."""
    value = os.environ.get("GAITLAB_BENCH_BASELINE")
    return Path(value).resolve() if value else None
