"""vsctl's modules import each other in layers: no circle, no import back up
(benchmarks/import_graph.py prints the graph)."""

from pathlib import Path

import pytest

from benchmarks.import_graph import ROOT, Analysis, analyse, read_graph, render


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


@pytest.fixture(scope="module")
def vsctl_graph() -> Analysis:
    return analyse(read_graph(ROOT))


def test_vsctl_has_no_circle_of_modules_importing_each_other(vsctl_graph):
    assert not vsctl_graph.module_circles, render(vsctl_graph)


def test_no_vsctl_import_runs_back_up_to_a_higher_layer(vsctl_graph):
    assert not vsctl_graph.upward, render(vsctl_graph)


def test_every_top_level_module_and_package_has_a_layer(vsctl_graph):
    an = vsctl_graph
    assert an.layers["vsctl.errors"] == 0
    assert an.layers["vsctl.cli"] == max(an.layers.values())  # the command line is on top
    assert len(an.layers) == len(an.graph.units) >= 20


def test_a_circle_of_two_modules_is_found_however_lazy_the_import(tmp_path):
    src = _tree(tmp_path, {
        "vsctl/__init__.py": "",
        "vsctl/report/__init__.py": "",
        "vsctl/report/drawer.py": "def draw():\n    from vsctl.report import pdf\n",
        "vsctl/report/pdf.py": "from . import drawer\n",
    })
    an = analyse(read_graph(src))
    assert an.module_circles == [["vsctl.report.drawer", "vsctl.report.pdf"]]
    assert not an.upward  # one unit: no import between units


def test_an_import_for_types_only_closes_no_circle_of_modules(tmp_path):
    src = _tree(tmp_path, {
        "vsctl/friction/bristle.py": "from vsctl.friction.result import Estimate\n",
        "vsctl/friction/result.py": ("from typing import TYPE_CHECKING\n"
                                     "if TYPE_CHECKING:\n"
                                     "    from vsctl.friction.bristle import BristleFit\n"),
    })
    an = analyse(read_graph(src))
    assert an.module_circles == []
    assert [i.typing_only for i in an.graph.imports] == [False, True]


def test_the_lighter_import_of_a_circle_of_units_is_the_one_running_back_up(tmp_path):
    src = _tree(tmp_path, {
        "vsctl/__init__.py": "__version__ = '0'\n",
        "vsctl/errors.py": "",
        "vsctl/velocity/rig.py": "from vsctl import __version__\nfrom vsctl.errors import X\n",
        "vsctl/velocity/offline.py": ("def zero_phase():\n"
                                      "    from vsctl.analysis.filters import filtfilt\n"),
        "vsctl/analysis/filters.py": "from vsctl.velocity.rig import df2t\n",
        "vsctl/analysis/sliding.py": ("from vsctl.analysis.filters import filtfilt\n"
                                      "from vsctl.velocity import rig\n"),
        "vsctl/analysis/info.py": ("from typing import TYPE_CHECKING\n"
                                   "if TYPE_CHECKING:\n"
                                   "    from ..replay import Result\n"),
        "vsctl/replay.py": "import vsctl.analysis.sliding\n",
    })
    an = analyse(read_graph(src))
    assert not an.module_circles
    assert an.upward == [("vsctl.analysis", "vsctl.replay"),
                         ("vsctl.velocity", "vsctl.analysis")]
    lines = {(i.path, i.line, i.lazy, i.typing_only) for a, b in an.upward
             for i in an.unit_edges[(a, b)]}
    assert lines == {("vsctl/velocity/offline.py", 2, True, False),
                     ("vsctl/analysis/info.py", 3, False, True)}
    assert an.layers == {"vsctl.errors": 0, "vsctl.velocity": 1, "vsctl.analysis": 2,
                         "vsctl.replay": 3}


def test_the_package_itself_is_no_edge_and_a_computed_name_is_listed_apart(tmp_path):
    src = _tree(tmp_path, {
        "vsctl/__init__.py": "import importlib\nimportlib.import_module('vsctl.api')\n",
        "vsctl/api.py": "from vsctl import __version__\n",
    })
    g = read_graph(src)
    assert g.imports == []
    assert g.dynamic == [("vsctl/__init__.py", 2)]


def test_the_script_checks_this_repository_and_fails_on_a_circle(tmp_path, capsys):
    from benchmarks.import_graph import main

    assert main(["--check"]) == 0
    out = capsys.readouterr().out
    assert "import circles of modules: 0" in out
    assert "imports that run back up (close a circle of units): 0" in out
    circle = _tree(tmp_path, {"vsctl/a.py": "import vsctl.b\n", "vsctl/b.py": "import vsctl.a\n"})
    assert main([str(circle), "--check"]) == 1
    assert main([str(circle)]) == 0  # printed, not checked
