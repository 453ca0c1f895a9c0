"""CI regression runs: re-run stored fits with the current code and compare each metric with the
stored one against a tolerance.

Metrics compared (flattened dotted names): `cost.total`, every leaf of `rms`, of `discontinuities`
(list items as `.0`…`.3`) and of `summary`. A metric passes when
    |new − stored| ≤ abs + rel · |stored|
with (abs, rel) from the tolerance document:
    {"default": {"abs": 1e-6, "rel": 1e-3},
     "metrics": {"rms.moments_Nm.*": {"abs": 0.5}, "summary.grf_percent_bw": {"rel": 0.05}}}
(`metrics` keys are shell-style patterns; the longest matching pattern wins). A metric missing from
the new fit fails; NaN equals NaN. A fit that cannot be re-run fails with the reason.
"""

from __future__ import annotations

import fnmatch
import math
import time
from collections.abc import Callable
from typing import Any
from xml.sax.saxutils import quoteattr

from sqlalchemy import select
from sqlalchemy.orm import Session

from gaitlab.app.core.storage import Storage
from gaitlab.app.db.models import Fit, Subject
from gaitlab.pipeline.documents.fit import subject_document
from gaitlab.pipeline.errors import GaitlabError

DEFAULT_TOLERANCE = {"default": {"abs": 1e-6, "rel": 1e-3}, "metrics": {}}
METRIC_GROUPS = ("rms", "discontinuities", "summary")


def flatten_metrics(fit_document: dict[str, Any]) -> dict[str, float | None]:
    """The comparable numbers of a gaitlab.fit.v1 document, by dotted name."""
    flat: dict[str, float | None] = {}
    total = (fit_document.get("cost") or {}).get("total")
    if isinstance(total, (int, float)):
        flat["cost.total"] = float(total)

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key in sorted(value):
                walk(f"{prefix}.{key}", value[key])
        elif isinstance(value, list):
            for index, item in enumerate(value):
                walk(f"{prefix}.{index}", item)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            flat[prefix] = float(value)
        elif value is None:
            flat[prefix] = None

    for group in METRIC_GROUPS:
        if group in fit_document:
            walk(group, fit_document[group])
    return flat


def check_tolerance(tolerance: dict[str, Any] | None) -> dict[str, Any]:
    """A validated tolerance document (GaitlabError saying what is wrong)."""
    tolerance = tolerance or DEFAULT_TOLERANCE
    if not isinstance(tolerance, dict) or set(tolerance) - {"default", "metrics"}:
        raise GaitlabError("a tolerance document has the keys 'default' and 'metrics' only")
    rules = [
        tolerance.get("default", DEFAULT_TOLERANCE["default"]),
        *(tolerance.get("metrics") or {}).values(),
    ]
    for rule in rules:
        if (
            not isinstance(rule, dict)
            or set(rule) - {"abs", "rel"}
            or not all(isinstance(v, (int, float)) and v >= 0 for v in rule.values())
        ):
            raise GaitlabError(f"tolerance rule {rule!r}: give 'abs' and/or 'rel' as numbers ≥ 0")
    return {
        "default": tolerance.get("default", DEFAULT_TOLERANCE["default"]),
        "metrics": dict(tolerance.get("metrics") or {}),
    }


def rule_for(name: str, tolerance: dict[str, Any]) -> dict[str, Any]:
    matches = [p for p in tolerance["metrics"] if fnmatch.fnmatchcase(name, p)]
    if not matches:
        return tolerance["default"]
    return {**tolerance["default"], **tolerance["metrics"][max(matches, key=len)]}


def compare(stored: dict[str, Any], new: dict[str, Any], tolerance: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per stored metric: {name, stored, new, diff, abs, rel, passed}."""
    rows = []
    for name, old in stored.items():
        rule = rule_for(name, tolerance)
        limit_abs, limit_rel = float(rule.get("abs", 0.0)), float(rule.get("rel", 0.0))
        value = new.get(name)
        if name not in new:
            passed, diff = False, None
        elif old is None or value is None or math.isnan(old) or math.isnan(value):
            passed = (old is None or math.isnan(old)) == (value is None or math.isnan(value))
            diff = None
        else:
            diff = abs(value - old)
            passed = diff <= limit_abs + limit_rel * abs(old)
        rows.append(
            {
                "name": name,
                "stored": old,
                "new": value,
                "diff": diff,
                "abs": limit_abs,
                "rel": limit_rel,
                "passed": bool(passed),
            }
        )
    return rows


def _subject_for_refit(session: Session, storage: Storage, fit: Fit) -> dict[str, Any]:
    """The gaitlab.subject.v1 input of a stored fit, rebuilt from its provenance."""
    subject = session.get_one(Subject, fit.subject_id)
    params = fit.provenance.get("parameters", {})
    inputs = fit.provenance.get("inputs", {})
    doc = {
        "schema": "gaitlab.subject.v1",
        "id": subject.code,
        "height_m": params.get("height_m", subject.height_m),
        "mass_kg": params.get("mass_kg", subject.mass_kg),
        "trials": [],
    }
    if params.get("segment_lengths_m"):
        doc["segment_lengths_m"] = params["segment_lengths_m"]
    if (subject.document or {}).get("markers"):
        doc["markers"] = subject.document["markers"]
    for role, sha in sorted(inputs.items()):
        path = str(storage.path_for(sha))
        if role.endswith(":walk"):
            doc["trials"].append(path)
        elif role.endswith(":static"):
            doc["static"] = path
        elif role == "fit_trial":
            doc["fit_trial"] = path
    return doc


def select_fits(session: Session, selection: dict[str, Any]) -> list[Fit]:
    query = select(Fit).order_by(Fit.id)
    if selection.get("fit_ids"):
        query = query.where(Fit.id.in_(selection["fit_ids"]))
    if selection.get("model"):
        query = query.where(Fit.model == selection["model"])
    if selection.get("subject_id"):
        query = query.join(Subject, Subject.id == Fit.subject_id).where(
            Subject.code == selection["subject_id"]
        )
    return list(session.scalars(query))


def regression_cases(session: Session, storage: Storage, selection: dict[str, Any]) -> list[dict[str, Any]]:
    cases = []
    for fit in select_fits(session, selection):
        cases.append(
            {
                "fit_id": fit.id,
                "model": fit.model,
                "seed": fit.provenance.get("parameters", {}).get("seed", 0),
                "subject": _subject_for_refit(session, storage, fit),
                "stored": flatten_metrics(fit.document or {}),
            }
        )
    return cases


def refit_with_pipeline(case: dict[str, Any]) -> dict[str, Any]:
    """The stored fit's inputs re-processed and re-fitted with this code (both may have changed)."""
    # deferred: CasADi/IPOPT load only in the job's child process, not in every API process
    from gaitlab.pipeline.fit.subject_fit import fit_subject  # noqa: PLC0415
    from gaitlab.pipeline.process_subject import process_subject  # noqa: PLC0415

    subject = subject_document(case["subject"])
    document = fit_subject(subject, process_subject(subject), model=case["model"], seed=case["seed"])
    return document.model_dump(by_alias=True, mode="json")


def no_match_result(selection: dict[str, Any] | None) -> dict[str, Any]:
    """The failing result of a selection that matches no stored fit: a regression run that checks
    nothing must not pass (in CI that would be a false green)."""
    described = (
        "the selection"
        if selection is None
        else ", ".join(f"{k}={v}" for k, v in sorted(selection.items())) or "all stored fits"
    )
    return {
        "fit_id": None,
        "model": (selection or {}).get("model"),
        "passed": False,
        "name": f"selection: {described}",
        "wall_s": 0.0,
        "metrics": [],
        "failed_metrics": [],
        "error": (
            "there is no stored fit to re-run" if selection == {} else f"no stored fit matches {described}"
        )
        + "; check the subject code "
        "and model, or store a fit first (POST /subjects/{id}/fits)",
    }


def run_cases(
    cases: list[dict[str, Any]],
    tolerance: dict[str, Any] | None,
    *,
    progress: Callable[[float], None] | None = None,
    refit: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
    selection: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Re-run each case (default: `refit_with_pipeline`) and compare:
    {"results": [per fit], "passed": all passed}. No case at all is one failing result
    (`no_match_result`), never an empty pass."""
    tolerance = check_tolerance(tolerance)
    refit = refit or refit_with_pipeline
    if not cases:
        return {"results": [no_match_result(selection)], "passed": False}
    results = []
    for index, case in enumerate(cases):
        started = time.perf_counter()
        try:
            new = flatten_metrics(refit(case))
            rows = compare(case["stored"], new, tolerance)
            error = None
        except Exception as exc:  # one fit that cannot be re-run fails that case only
            rows, error = (
                [],
                f"{type(exc).__name__}: {exc}" if not isinstance(exc, GaitlabError) else str(exc),
            )
        passed = error is None and all(r["passed"] for r in rows)
        results.append(
            {
                "fit_id": case["fit_id"],
                "model": case["model"],
                "passed": passed,
                "name": f"fit {case['fit_id']} ({case['model']})",
                "error": error,
                "wall_s": time.perf_counter() - started,
                "failed_metrics": [r["name"] for r in rows if not r["passed"]],
                "metrics": rows,
            }
        )
        if progress:
            progress((index + 1) / len(cases))
    return {"results": results, "passed": all(r["passed"] for r in results)}


def junit_xml(results: list[dict[str, Any]], suite: str = "gaitlab.regress") -> str:
    """JUnit XML: one test case per fit; a failure lists the metrics out of tolerance."""
    failures = sum(not r["passed"] for r in results)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<testsuite name={quoteattr(suite)} tests="{len(results)}" failures="{failures}">',
    ]
    for r in results:
        name = quoteattr(result_name(r))
        lines.append(
            f'  <testcase classname={quoteattr(suite)} name={name} time="{r.get("wall_s", 0.0):.3f}">'
        )
        if not r["passed"]:
            bad = [m for m in r["metrics"] if not m["passed"]]
            message = r["error"] or f"{len(bad)} metric(s) out of tolerance"
            body = "\n".join(
                f"{m['name']}: stored {m['stored']} new {m['new']} (abs {m['abs']}, rel {m['rel']})"
                for m in bad
            )
            lines.append(f"    <failure message={quoteattr(message)}>{_escape(body)}</failure>")
        lines.append("  </testcase>")
    lines.append("</testsuite>")
    return "\n".join(lines) + "\n"


def result_name(result: dict[str, Any]) -> str:
    return result.get("name") or f"fit {result['fit_id']} ({result['model']})"


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
