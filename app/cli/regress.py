"""`gaitlab regress [--url URL | --database-url URL] [--tolerance FILE] [--junit OUT.xml]
[--subject ID] [--model sum|continuous]`: re-run stored fits with this code, compare each metric
with the stored one; exit 1 when anything is out of tolerance (2 on a usage/input error).

--url: ask a running service (POST /regressions, token from GAITLAB_TOKEN or --token-file) and
wait for its result. --database-url (or neither: the configured database): re-run here.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import httpx

from gaitlab.app.core.config import load_settings
from gaitlab.app.core.errors import raise_for_problem
from gaitlab.app.core.storage import storage_for
from gaitlab.app.db.setup import open_database
from gaitlab.app.services.regress import check_tolerance, junit_xml, regression_cases, result_name, run_cases
from gaitlab.pipeline.errors import GaitlabError

EXIT_OUT_OF_TOLERANCE = 1


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab regress`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--url", help="a running gaitlab service, e.g. http://127.0.0.1:8000")
    where.add_argument("--database-url", help="the service's database (default: DATABASE_URL)")
    parser.add_argument("--tolerance", type=Path, help="tolerance JSON (docs/service.md)")
    parser.add_argument("--junit", type=Path, help="write JUnit XML here")
    parser.add_argument("--subject", help="only this subject's fits")
    parser.add_argument("--model", choices=["sum", "continuous"], help="only fits of this model")
    parser.add_argument("--token-file", type=Path, help="file holding the API token (with --url)")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds to wait (--url)")
    parser.set_defaults(func=run)


def _tolerance(path: Path | None) -> dict[str, Any]:
    if path is None:
        return check_tolerance(None)
    try:
        return check_tolerance(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError) as error:
        raise GaitlabError(f"cannot read the tolerance file {path}: {error}") from None


def run(args: argparse.Namespace) -> int:
    tolerance = _tolerance(args.tolerance)
    selection = {k: v for k, v in (("subject_id", args.subject), ("model", args.model)) if v}
    results = _remote(args, selection, tolerance) if args.url else _local(args, selection, tolerance)
    for r in results:
        verdict = "PASS" if r["passed"] else "FAIL"
        why = r["error"] or ", ".join(r["failed_metrics"][:5])
        print(f"{verdict} {result_name(r)} {why}".rstrip())
    failed = sum(not r["passed"] for r in results)
    print(f"{len(results) - failed} passed, {failed} failed")
    if args.junit:
        args.junit.write_text(junit_xml(results), encoding="utf-8")
    return EXIT_OUT_OF_TOLERANCE if failed else 0


def _local(
    args: argparse.Namespace, selection: dict[str, Any], tolerance: dict[str, Any]
) -> list[dict[str, Any]]:
    settings = load_settings()
    if args.database_url:
        settings = settings.with_overrides(database_url=args.database_url)
    db = open_database(settings)
    try:
        with db.read() as session:
            cases = regression_cases(session, storage_for(settings), selection)
    finally:
        db.dispose()
    return run_cases(cases, tolerance, selection=selection)["results"]


def _remote(
    args: argparse.Namespace, selection: dict[str, Any], tolerance: dict[str, Any]
) -> list[dict[str, Any]]:
    token = args.token_file.read_text().strip() if args.token_file else os.environ.get("GAITLAB_TOKEN", "")
    if not token:
        raise GaitlabError("--url needs a token: set GAITLAB_TOKEN or pass --token-file")
    headers = {"Authorization": f"Bearer {token}"}
    base = args.url.rstrip("/")
    try:
        with httpx.Client(base_url=base, headers=headers, timeout=30) as client:
            answer = client.post("/regressions", json={**selection, "tolerance": tolerance})
            raise_for_problem(answer)
            regression_id = answer.json()["regression_id"]
            deadline = time.monotonic() + args.timeout
            while True:
                answer = client.get(f"/regressions/{regression_id}")
                raise_for_problem(answer)
                body = answer.json()
                if body["state"] in ("succeeded", "failed"):
                    break
                if time.monotonic() > deadline:
                    raise GaitlabError(f"regression {regression_id} did not finish in {args.timeout:g} s")
                time.sleep(1.0)
    except httpx.HTTPError as error:
        raise GaitlabError(f"cannot reach {base}: {error}") from None
    if body["state"] == "failed" and not body.get("results"):
        raise GaitlabError(f"regression {regression_id} failed: {body.get('error')}")
    return body.get("results") or []
