"""`gaitlab demo`: process the shipped PiG_Motion3_FF.c3d with its static trial and summarise it.

This is what `make demo` runs: a quick check that the pipeline works on this machine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gaitlab.app.cli.process import one_line_usage_errors
from gaitlab.pipeline.errors import GaitlabError

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
WALK, STATIC = DATA / "PiG_Motion3_FF.c3d", DATA / "PiG_Calibration3_FF.c3d"


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab demo`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.set_defaults(func=run)
    one_line_usage_errors(parser)


def run(args: argparse.Namespace) -> int:
    # deferred: the pipeline's imports (numpy, scipy, ezc3d: ~1.3 s) only when the demo runs, not for its --help
    from gaitlab.pipeline.process import process_trial  # noqa: PLC0415

    for path in (WALK, STATIC):
        if not path.exists():
            raise GaitlabError(f"the demo trial {path} is missing; reinstall from a full checkout")
    document = process_trial(WALK, static_path=STATIC)
    sys.stdout.write("\n".join(summary_lines(document)) + "\n")
    return 0


def summary_lines(document) -> list[str]:
    """A short human summary of a `TrialDocument`."""
    d = document
    lines = [
        (
            f"trial     {Path(d.source.path).name} ({d.source.format}, {d.marker_rate_hz:g} Hz markers"
            f", {d.analog_rate_hz or 0:g} Hz analog, {len(d.time_s)} frames)"
        ),
        f"lab axes  up {d.lab_axes.vertical}, walking {d.lab_axes.progression}",
        "markers   " + " ".join(f"{k}={v}" if k != v else k for k, v in d.markers_used.items()),
        (
            f"pelvis    width {d.pelvis.width_mm:.1f} mm, depth {d.pelvis.depth_mm:.1f} mm "
            f"(from the {d.pelvis.from_trial} trial), hip centres: {d.pelvis.hip_centre_method}"
        ),
    ]
    for c in d.contacts:
        end = f"{c.end_s:.3f}" if c.end_s is not None else "end of trial"
        lines.append(
            f"contact   plate {c.plate}: {c.side or '?'} {c.start_s:.3f}–{end} s, "
            + ("clean" if c.clean else f"NOT clean ({c.reason})")
        )
    for e in d.events:
        lines.append(f"event     {e.time_s:6.3f} s  {e.side:5} {e.kind:12} ({e.source})")
    if d.cycle is None:
        lines.append(f"cycle     none: {d.cycle_error}")
    else:
        c = d.cycle
        lines.append(
            f"cycle     lead {c.lead_side}: contact {c.start_s:.3f} s, trail toe-off "
            f"{c.toe_off_s:.3f} s, trail contact {c.end_s:.3f} s "
            f"(double support {c.toe_off_s - c.start_s:.3f} s, "
            f"single support {c.end_s - c.toe_off_s:.3f} s)"
        )
    if d.speed_m_s is not None:
        lines.append(f"speed     {d.speed_m_s:.2f} m/s")
    if d.cadence_steps_min is not None:
        lines.append(f"cadence   {d.cadence_steps_min:.1f} steps/min (from the half cycle)")
    lines += [f"warning   {w}" for w in d.warnings]
    return lines
