"""`gaitlab study MANIFEST [-o STUDY] [--model sum|continuous|both] [--jobs N]`: every subject of a
cohort processed and fitted in parallel, with progress, into a study folder with one document per
trial and fit and the cohort report (thesis Tables 6.1–6.3, 6.5, Figures 6.15–6.17; JSON, CSV,
HTML). Run it again to resume: finished documents are kept (keyed by input hash and code version).
`gaitlab study import STUDY --url URL` puts a study's subjects into a running service as a cohort.
Exit 0 when every subject was fitted, 1 when some failed (the report names them and why).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import IO, Any

from gaitlab.app.core.version import code_version
from gaitlab.app.study import remote
from gaitlab.app.study.manifest import read_manifest
from gaitlab.app.study.report import write_report
from gaitlab.app.study.runner import Outcome, default_jobs, load_fit, run_plans
from gaitlab.app.study.store import Study
from gaitlab.pipeline.documents.fit import SubjectDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.cohort import CohortEntry
from gaitlab.pipeline.fit.sum_model import MOMENT_MODES
from gaitlab.pipeline.process_subject import fit_trial_paths

MODELS = {"sum": ("sum",), "continuous": ("continuous",), "both": ("sum", "continuous")}


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab study`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument(
        "manifest",
        metavar="MANIFEST",
        help="CSV or JSON manifest, or a folder of subject folders; or 'import' followed by a study folder",
    )
    parser.add_argument("study", nargs="?", metavar="STUDY", help="(with import) the study folder")
    parser.add_argument(
        "-o", "--out", metavar="STUDY", help="the study folder (default ./study-<manifest name>)"
    )
    parser.add_argument(
        "--model",
        choices=tuple(MODELS),
        default="sum",
        help="the model to fit to every subject (default sum)",
    )
    parser.add_argument(
        "--jobs", type=int, default=default_jobs(), help="worker processes (default: every core)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the fits' multi-start (deterministic)")
    parser.add_argument(
        "--moments",
        choices=tuple(MOMENT_MODES),
        default="tracked",
        help="tracked (default): the Sum fits' moments are pulled toward each trial's own inverse "
        "dynamics; predicted: not, as in the thesis, so Table 6.1's moment column is an independent check",
    )
    parser.add_argument("--url", help="a running gaitlab service: fit through its queue instead of here")
    parser.add_argument("--token", help="API token for --url (default: $GAITLAB_TOKEN)")
    parser.set_defaults(func=run)


class ProgressBar:
    """One line on stderr: fits done / total, cached, failed, rate (fits per minute) and ETA."""

    def __init__(self, total: int, stream: IO[str] | None = None):
        self.total, self.stream, self.started = total, stream or sys.stderr, time.monotonic()
        self.done = self.cached = self.failed = self.computed = 0
        self.tty = self.stream.isatty()

    def update(self, outcome: Outcome) -> None:
        self.cached += len(outcome.cached)
        self.computed += len(outcome.fitted)
        self.failed += len(outcome.failed)
        self.done += len(outcome.cached) + len(outcome.fitted) + len(outcome.failed)
        self.show(f"{outcome.subject_id} " + ("failed" if outcome.failed else "done"))

    def rate_per_min(self) -> float:
        elapsed = time.monotonic() - self.started
        return 60.0 * self.computed / elapsed if elapsed > 0 else 0.0

    def show(self, note: str = "") -> None:
        width, frac = 30, self.done / self.total if self.total else 1.0
        bar = "#" * int(width * frac) + "." * (width - int(width * frac))
        rate = self.rate_per_min()
        left = (self.total - self.done) / rate * 60.0 if rate > 0 else None
        eta = "--:--" if left is None else f"{int(left // 60):d}:{int(left % 60):02d}"
        line = (
            f"gaitlab study: [{bar}] {self.done}/{self.total} fits ({self.cached} already done, "
            f"{self.failed} failed) {rate:.1f} fits/min ETA {eta} {note}"
        )
        print(
            ("\r" + line + "\x1b[K") if self.tty else line,
            end="" if self.tty else "\n",
            file=self.stream,
            flush=True,
        )

    def finish(self) -> None:
        if self.tty:
            print(file=self.stream)


def _default_out(manifest: str) -> Path:
    return Path.cwd() / f"study-{Path(manifest).resolve().stem}"


def run(args: argparse.Namespace) -> int:
    if args.manifest == "import":
        if not args.study or not args.url:
            raise GaitlabError("usage: gaitlab study import STUDY --url URL [--token TOKEN] [--model ...]")
        study = Study(args.study, code_version())
        return _run_remote(args, study, remote.study_subjects(study.root), MODELS[args.model], "import")
    if args.study:
        raise GaitlabError(f"unexpected argument {args.study!r}; the study folder is given with -o")
    if args.jobs < 1:
        raise GaitlabError("--jobs must be at least 1")
    subjects = read_manifest(args.manifest)
    models = MODELS[args.model]
    study = Study(args.out or _default_out(args.manifest), code_version())
    study.root.mkdir(parents=True, exist_ok=True)
    study.remove_stale_temps()
    study.write_manifest(subjects)
    if args.url:
        if args.moments != "tracked":
            raise GaitlabError(
                "--moments predicted is not available through a service (its fits use the default); "
                "run the study here, without --url"
            )
        return _run_remote(args, study, subjects, models, Path(args.manifest).name)
    settings = MOMENT_MODES[args.moments]
    plans = [study.plan(s, fit_trial_paths(s), models, args.seed, settings) for s in subjects]
    bar = ProgressBar(len(plans) * len(models))
    bar.show("starting")
    started = time.monotonic()
    try:
        outcomes = run_plans(plans, args.jobs, bar.update, args.seed)
    except KeyboardInterrupt:
        bar.finish()
        study.remove_stale_temps()  # the stopped workers' unfinished files (never renamed into place)
        print(
            f"gaitlab study: interrupted; {bar.done} of {bar.total} fits are in {study.root}. Run the same "
            "command again to resume (finished documents are kept)",
            file=sys.stderr,
        )
        raise
    bar.finish()
    run_info = _run_info(bar, started, f"{args.jobs} worker processes")
    run_info["fit_wall_s"] = [w for o in outcomes for w in o.fit_wall_s]
    fits = {(p.subject.id, m): p.fit_docs[m] for p in plans for m in models}
    return _report(study, subjects, models, outcomes, fits, run_info, Path(args.manifest).name)


def _run_remote(
    args: argparse.Namespace,
    study: Study,
    subjects: list[SubjectDocument],
    models: tuple[str, ...],
    name: str,
) -> int:
    bar = ProgressBar(len(subjects) * len(models))
    bar.show(f"through {args.url}")
    started = time.monotonic()
    outcomes = remote.run_remote(
        study, subjects, models, args.url, remote.token(args.token), args.seed, on_outcome=bar.update
    )
    bar.finish()
    fits = {(s.id, m): remote.remote_fit_path(study, s.id, m) for s in subjects for m in models}
    code = _report(
        study, subjects, models, outcomes, fits, _run_info(bar, started, f"the service at {args.url}"), name
    )
    print(
        f"gaitlab study: the subjects are the service's cohort: {args.url.rstrip('/')}/cohort/report",
        file=sys.stderr,
    )
    return code


def _run_info(bar: ProgressBar, started: float, where: str) -> dict[str, Any]:
    wall = time.monotonic() - started
    return {
        "where": where,
        "wall_s": wall,
        "fits_computed": bar.computed,
        "fits_already_done": bar.cached,
        "fits_failed": bar.failed,
        "fits_per_minute": bar.rate_per_min() if bar.computed else None,
        "summary": f"{bar.computed} fits computed, {bar.cached} already done, {bar.failed} failed, in "
        f"{wall:.0f} s with {where}",
    }


def _report(
    study: Study,
    subjects: list[SubjectDocument],
    models: tuple[str, ...],
    outcomes: list[Outcome],
    fits: dict[tuple[str, str], Path],
    run_info: dict[str, Any],
    name: str,
) -> int:
    failed = {m: {o.subject_id: o.failed[m] for o in outcomes if m in o.failed} for m in models}
    for model in models:
        entries = [
            CohortEntry(load_fit(fits[(s.id, model)]), s.height_m, s.mass_kg)
            for s in subjects
            if fits[(s.id, model)].is_file()
        ]
        folder = study.root / "report" / model
        if entries:
            report = write_report(
                folder,
                model,
                entries,
                failed[model],
                {"study": name, "code_version": study.code_version, "run": run_info},
            )
            print(
                f"gaitlab study: {model}: {len(entries)} of {len(subjects)} subjects fitted; "
                f"{_means_line(report['table_6_1_means'])}; report in {folder / 'index.html'}",
                file=sys.stderr,
            )
        for subject_id, reason in failed[model].items():
            print(f"gaitlab study: {model}: {subject_id} failed: {reason}", file=sys.stderr)
    print(f"gaitlab study: {run_info['summary']}", file=sys.stderr)
    return 1 if any(failed.values()) else 0


def _means_line(means: dict[str, Any]) -> str:
    shown = {k: "—" if v is None else f"{v:.2f}" for k, v in means.items()}
    return (
        f"cohort means {shown['segment_angle_deg']}° / {shown['joint_centre_mm']} mm / "
        f"{shown['moment_Nm']} N·m / {shown['grf_percent_bw']} %BW"
    )
