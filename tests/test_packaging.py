"""The distribution installs app/ and pipeline/ as gaitlab.app and gaitlab.pipeline, every package listed."""

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def package_folders() -> set[str]:
    found = set()
    for top in ("app", "pipeline"):
        for init in (REPO / top).rglob("__init__.py"):
            if "__pycache__" not in init.parts:
                found.add("gaitlab." + ".".join(init.parent.relative_to(REPO).parts))
    return found


def test_every_package_folder_is_installed():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert config["package-dir"] == {"gaitlab.app": "app", "gaitlab.pipeline": "pipeline"}
    assert set(config["packages"]) == package_folders()


def test_the_product_does_not_claim_app_or_pipeline():
    import gaitlab.app
    import gaitlab.pipeline

    assert Path(gaitlab.app.__path__[0]).name == "app"
    assert Path(gaitlab.pipeline.__path__[0]).name == "pipeline"
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert config["project"]["scripts"]["gaitlab"].startswith("gaitlab.app.")
