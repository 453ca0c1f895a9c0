"""Check a whole folder of lab files before uploading it: which trials process, and what needs attention.

`gaitlab check-files DIR [--json] [--markers MAP.json]` processes every C3D and Nexus CSV file under
DIR (recursively, in name order; the format is told from the content) exactly as `gaitlab process`
would, and prints one line per file: processed or the error; the marker convention recognised;
the plates and their C3D types; the contacts (clean of all); the half cycle found (or why not);
the number of warnings. A summary line follows. Files that are neither C3D nor Nexus CSV (videos,
Nexus .enf/.x1d session files, …) are counted as skipped. With `--json` one JSON document
(`gaitlab.check-files.v1`) is printed instead. Exit status 0 when every trial file processed,
1 when some did not (the lines say why), 70 when gaitlab itself failed on a file (a bug: that
file's line says so; the other files are still checked).
"""

from __future__ import annotations

import argparse
import json
import traceback
from pathlib import Path
from typing import Any

from gaitlab.app.cli.process import load_marker_map, one_line_usage_errors
from gaitlab.pipeline.errors import GaitlabError, escape_controls
from gaitlab.pipeline.io.read import read_trial, trial_format
from gaitlab.pipeline.process import process_read_trial

SCHEMA = "gaitlab.check-files.v1"
EXIT_SOME_FAILED = 1
EXIT_INTERNAL_ERROR = 70


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab check-files`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument("folder", metavar="DIR", help="folder of C3D / Nexus CSV trials (recursive)")
    parser.add_argument("--json", action="store_true", help="print one JSON document instead")
    parser.add_argument(
        "--markers", metavar="MAP.json", help="marker map used for every file (as for `gaitlab process`)"
    )
    parser.set_defaults(func=run)
    one_line_usage_errors(parser)


def run(args: argparse.Namespace) -> int:
    folder = Path(args.folder)
    if not folder.is_dir():
        raise GaitlabError(f"{args.folder} is not a folder; give the folder of trial files to check")
    marker_map = load_marker_map(args.markers) if args.markers else None
    results, skipped = [], 0
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        if not _is_trial_file(path):
            skipped += 1
            continue
        result = check_file(path, marker_map)
        results.append(result)
        if not args.json:
            print(_line(path.relative_to(folder), result), flush=True)
    summary = _summary(results, skipped)
    if args.json:
        print(
            json.dumps(
                {"schema": SCHEMA, "folder": str(folder), "files": results, "summary": summary},
                allow_nan=False,
            )
        )
    else:
        print(_summary_line(summary))
    if summary["internal_errors"]:
        return EXIT_INTERNAL_ERROR
    return EXIT_SOME_FAILED if summary["failed"] else 0


def _is_trial_file(path: Path) -> bool:
    """A C3D or Nexus CSV by content; files named .c3d/.csv are always checked (and may fail)."""
    if path.suffix.lower() in (".c3d", ".csv"):
        return True
    try:
        trial_format(path)
        return True
    except GaitlabError:
        return False


def check_file(path: Path, marker_map: dict[str, str] | None) -> dict[str, Any]:
    """One file's result (the `files[]` entry of the JSON document)."""
    result: dict[str, Any] = {"path": escape_controls(str(path)), "processed": False, "error": None}
    try:
        trial = read_trial(path)
        document = process_read_trial(trial, path, marker_map=marker_map)
    except GaitlabError as error:
        return {**result, "error": str(error)}
    except Exception as error:  # a bug: reported on this file's line, exit 70
        return {
            **result,
            "error": f"internal error ({type(error).__name__}: {error}); this is a "
            "bug, please report it with the file",
            "internal_error": traceback.format_exc(limit=5),
        }
    cycle = document.cycle
    return {
        **result,
        "processed": True,
        "format": trial.source_format,
        "convention": document.marker_convention,
        "plates": [{"index": p.index, "type": p.plate_type} for p in trial.plates],
        "contacts": len(document.contacts),
        "clean_contacts": sum(1 for c in document.contacts if c.clean),
        "half_cycle": None
        if cycle is None
        else {"lead_side": cycle.lead_side, "start_s": cycle.start_s, "end_s": cycle.end_s},
        "cycle_error": document.cycle_error,
        "warnings": len(document.warnings),
    }


def _line(relative: Path, result: dict[str, Any]) -> str:
    name = escape_controls(str(relative))  # a file name can hold an escape sequence
    if not result["processed"]:
        return f"FAIL  {name}: {result['error']}"
    plates = result["plates"]
    types = sorted({str(p["type"]) if p["type"] is not None else "?" for p in plates})
    plate_text = f"{len(plates)} plate(s) (type {', '.join(types)})" if plates else "no plates"
    cycle = result["half_cycle"]
    cycle_text = (
        f"half cycle {cycle['lead_side']} {cycle['start_s']:.3f}–{cycle['end_s']:.3f} s"
        if cycle
        else f"no half cycle ({result['cycle_error'] or 'none found'})"
    )
    return (
        f"OK    {name}: {result['convention'] or 'no known convention'}; {plate_text}; "
        f"contacts {result['contacts']} ({result['clean_contacts']} clean); {cycle_text}; "
        f"{result['warnings']} warning(s)"
    )


def _summary(results: list[dict[str, Any]], skipped: int) -> dict[str, Any]:
    processed = sum(1 for r in results if r["processed"])
    internal = sum(1 for r in results if "internal_error" in r)
    return {
        "files": len(results),
        "processed": processed,
        "failed": len(results) - processed,
        "internal_errors": internal,
        "with_half_cycle": sum(1 for r in results if r.get("half_cycle")),
        "skipped_not_trial_files": skipped,
    }


def _summary_line(summary: dict[str, Any]) -> str:
    text = (
        f"{summary['files']} trial file(s): {summary['processed']} processed "
        f"({summary['with_half_cycle']} with a half cycle), {summary['failed']} failed"
    )
    if summary["internal_errors"]:
        text += f" ({summary['internal_errors']} by a gaitlab bug)"
    if summary["skipped_not_trial_files"]:
        text += f"; {summary['skipped_not_trial_files']} other file(s) skipped (not C3D or Nexus CSV)"
    return text
