"""What a newcomer meets first (issue 14.6): `make serve` installs the runtime only (pip's progress
on), `--version`, help text on every command and option, `gaitlab regress` failing — with a failing
JUnit case — when its selection matches no stored fit, and `gaitlab fit`'s human summary."""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from gaitlab.app.cli.fit import summary_text
from gaitlab.app.cli.main import build_parser, main, undocumented

from svc_helpers import GAITLAB, REPO, fast_settings, service_env


def dry_run(tmp_path, target: str) -> str:
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(REPO / name, tmp_path / name)
    return subprocess.run(
        ["make", "-n", target], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_serve_installs_the_runtime_only_with_progress(tmp_path):
    serve = dry_run(tmp_path, "serve")
    # the runtime and the fast HTTP layer (httptools + uvloop), never the test tools
    assert "pip install --progress-bar on -e '.[fast]'" in serve and "[test" not in serve
    assert "--quiet" not in serve and "gaitlab warm-up" in serve and "gaitlab serve" in serve
    test = dry_run(tmp_path, "test")
    assert "-e '.[test]'" in test and "pytest" in test


def test_version_and_help_everywhere(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.startswith("gaitlab 0.")
    assert undocumented(build_parser()) == []


def test_regress_with_no_matching_fit_fails_with_a_junit_failure(tmp_path):
    settings = fast_settings(tmp_path / "data", f"sqlite:///{tmp_path / 'db.sqlite3'}")
    junit = tmp_path / "out.xml"
    run = subprocess.run(
        [*GAITLAB, "regress", "--subject", "NOPE", "--junit", str(junit)],
        env=service_env(settings),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 1, run.stdout + run.stderr
    assert "0 passed, 1 failed" in run.stdout and "no stored fit matches subject_id=NOPE" in run.stdout
    suite = ET.parse(junit).getroot()
    assert suite.get("tests") == "1" and suite.get("failures") == "1"
    assert "NOPE" in suite.find("testcase/failure").get("message")


def test_fit_summary_is_for_people():
    text = summary_text(
        {
            "model": "sum",
            "subject_id": "S1",
            "trial_sha256": "ab" * 32,
            "summary": {
                "segment_angle_deg": 2.345,
                "joint_centre_mm": 11.0,
                "moment_Nm": None,
                "grf_percent_bw": 4.5,
            },
            "phases": [{"name": "ds", "start_s": 0.0, "end_s": 0.12}],
            "warnings": ["the optimiser stopped at its iteration limit"],
        },
        75.2,
        "fit.json",
    )
    assert "done in 1:15" in text and "RMS segment angles:   2.35 °" in text
    assert "RMS joint moments:    —" in text and "warning: the optimiser" in text and "fit.json" in text


def test_help_and_one_command_import_only_that_command(tmp_path):
    """`gaitlab --help` imports no command module (SciPy, SQLAlchemy, uvicorn stay out); a
    command imports its own module only, and its help is the table's."""
    probe = (
        "import sys; from gaitlab.app.cli.main import main\n"
        "try: main(sys.argv[1:])\n"
        "except SystemExit: pass\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'sqlalchemy', 'uvicorn'))\n"
        "cli = sorted(m.rsplit('.', 1)[1] for m in sys.modules if m.startswith('gaitlab.app.cli.'))\n"
        "print(heavy[:3], cli)"
    )

    def imported(*argv: str) -> str:
        return (
            subprocess.run(
                [sys.executable, "-c", probe, *argv], capture_output=True, text=True, check=True, cwd=REPO
            )
            .stdout.strip()
            .splitlines()[-1]
        )

    assert imported("--help") == "[] ['main']"
    # demo's module and its own imports (process's usage-error helper, output), no other command
    assert imported("demo", "--help") == "[] ['demo', 'main', 'output', 'process']"
    assert (
        "process a walking trial"
        in subprocess.run(
            [sys.executable, "-m", "gaitlab.app", "--help"], capture_output=True, text=True, check=True
        ).stdout
    )


def test_warm_up_fits_the_demo_trial_through_gaitlab_fit(capsys):
    """`make install` runs `gaitlab warm-up`: it goes through `gaitlab fit`'s own parser, so a new
    fit option cannot break it (a missing `--moments` default once did, in `make install`)."""
    assert main(["warm-up"]) == 0
    err = capsys.readouterr().err
    assert "gaitlab warm-up: done in" in err and "RMS" in err
