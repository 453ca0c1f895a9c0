"""No import cycles and no cross-module private imports among gaitlab's own modules
(tools/import_graph.py reads the source; run it for the report:
`python tools/import_graph.py`)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("import_graph", REPO / "tools" / "import_graph.py")
import_graph = importlib.util.module_from_spec(_spec)
sys.modules["import_graph"] = import_graph  # dataclasses look their module up by name
_spec.loader.exec_module(import_graph)


def test_the_product_has_no_import_cycle():
    graph = import_graph.build()
    assert len(graph.modules) > 100 and sum(map(len, graph.edges.values())) > 300  # it read the tree
    assert import_graph.cycles(graph.edges) == []


def test_the_pipeline_imports_nothing_from_the_service():
    edges = import_graph.build().edges
    assert [
        (a, b)
        for a, targets in edges.items()
        for b in targets
        if a.startswith("gaitlab.pipeline") and b.startswith("gaitlab.app")
    ] == []


def test_no_module_imports_another_modules_private_names():
    assert import_graph.build().private == []


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return tmp_path


def test_the_checker_finds_a_cycle_through_a_package_init_and_a_function_level_import(tmp_path):
    repo = _tree(
        tmp_path,
        {
            "pipeline/__init__.py": "",
            "pipeline/models/__init__.py": "from gaitlab.pipeline.models.ladder import build\nTABLE = {}\n",
            "pipeline/models/ladder.py": "def build():\n    from gaitlab.pipeline.models import TABLE\n",
            "pipeline/a.py": "from gaitlab.pipeline import b\n",
            "pipeline/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from gaitlab.pipeline import a\n",
            "app/__init__.py": "",
        },
    )
    graph = import_graph.build(repo)
    assert import_graph.cycles(graph.edges) == [["gaitlab.pipeline.models", "gaitlab.pipeline.models.ladder"]]


def test_the_checker_finds_private_names_but_allows_a_private_module_inside_its_package(tmp_path):
    repo = _tree(
        tmp_path,
        {
            "pipeline/__init__.py": "",
            "pipeline/grf.py": "def _states():\n    pass\n",
            "pipeline/inverse.py": "from gaitlab.pipeline.grf import _states\n",
            "pipeline/uses.py": "from gaitlab.pipeline import grf\ngrf._states()\n",
            "app/__init__.py": "",
            "app/bench/__init__.py": "",
            "app/bench/_chain.py": "",
            "app/bench/dynamics.py": "from gaitlab.app.bench import _chain\n",
            "app/other.py": "from gaitlab.app.bench import _chain\n",
        },
    )
    found = "\n".join(import_graph.build(repo).private)
    assert "gaitlab.pipeline.inverse imports gaitlab.pipeline.grf._states" in found
    assert "gaitlab.pipeline.uses uses gaitlab.pipeline.grf._states" in found
    assert "gaitlab.app.other imports the private module gaitlab.app.bench._chain" in found
    assert "gaitlab.app.bench.dynamics" not in found
