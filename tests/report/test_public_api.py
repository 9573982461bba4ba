"""vsctl draws with matplotlib's public API only and leaves matplotlib (and fontTools, its font
subsetter) as it found them: a scan of vsctl/'s source, and the process's state around a
report."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import vsctl

GUESTS = ("matplotlib", "fontTools", "cycler")  # the drawing's libraries
SOURCE = Path(vsctl.__file__).parent


def _is_guest(module: str | None) -> bool:
    return module is not None and module.split(".")[0] in GUESTS


# public names that begin with an underscore (namedtuple's, so as not to clash with fields)
PUBLIC_UNDERSCORED = {"_asdict", "_replace", "_fields", "_field_defaults", "_make"}


def _private(name: str) -> bool:
    return (name.startswith("_") and not (name.startswith("__") and name.endswith("__"))
            and name not in PUBLIC_UNDERSCORED)


def _root(node: ast.AST) -> str | None:
    """The name an expression such as ``a.b(c).d`` starts from."""
    while isinstance(node, ast.Attribute | ast.Call | ast.Subscript):
        node = node.func if isinstance(node, ast.Call) else node.value
    return node.id if isinstance(node, ast.Name) else None


def _own_private_names(files: list[Path]) -> set[str]:
    """Every private name vsctl defines itself: functions, classes, module globals and
    attributes it assigns (``self._x = ...``), parameters and keywords."""
    names: set[str] = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.arg):
                names.add(node.arg)
            elif isinstance(node, ast.alias):
                names.add(node.asname or node.name)
    return {n for n in names if _private(n)}


def _guest_class(objects: dict[str, tuple[str, str]], base: ast.expr) -> type | None:
    """The guest's class a class statement's base names, if it is one imported by name."""
    import importlib

    if not (isinstance(base, ast.Name) and base.id in objects):
        return None
    module, name = objects[base.id]
    got = getattr(importlib.import_module(module), name, None)
    return got if isinstance(got, type) else None


def violations(root: Path) -> list[str]:
    """Where the Python source under ``root`` uses matplotlib, fontTools or cycler other than
    through their public API, or changes them: a private module or name imported from them,
    a private method of theirs overridden in a subclass (``LogFormatter._num_to_string``),
    and in a module that imports them a private attribute read that vsctl does not define
    itself (``line._dash_pattern``, ``font._layout``), an assignment to an attribute of
    anything but ``self``/``cls`` or an object another library's or vsctl's own callable
    made (a guest's global, class or object: ``options.x = ...``,
    ``line._vsctl_reference = True``), ``setattr``, ``vars(...)`` or ``__dict__``; anywhere,
    an assignment to an item of ``rcParams`` or ``rcParams.update``, matplotlib's backend
    chosen (``matplotlib.use``) or pyplot imported (its global figure manager)."""
    files = sorted(root.rglob("*.py"))
    own = _own_private_names(files)
    found: list[str] = []
    for path in files:
        tree = ast.parse(path.read_text("utf-8"))
        where = path.relative_to(root.parent)

        def say(node: ast.AST, what: str, where: Path = where) -> None:
            found.append(f"{where}:{getattr(node, 'lineno', 0)}: {what}")

        guest_names: set[str] = set()
        guest_objects: dict[str, tuple[str, str]] = {}  # name → (module, name in it)
        other_names: set[str] = set()  # imported from other libraries, and vsctl's own
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom) and not _is_guest(
                    node.module if isinstance(node, ast.ImportFrom) else node.names[0].name):
                other_names.update((a.asname or a.name).split(".")[0] for a in node.names)
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if _is_guest(alias.name):
                        guest_names.add(alias.asname or alias.name.split(".")[0])
                        if any(_private(p) for p in alias.name.split(".")):
                            say(node, f"imports the private module {alias.name}")
                        if alias.name.startswith("matplotlib.pyplot"):
                            say(node, "imports pyplot")
            elif isinstance(node, ast.ImportFrom) and _is_guest(node.module):
                module = node.module or ""
                if any(_private(p) for p in module.split(".")):
                    say(node, f"imports from the private module {module}")
                for alias in node.names:
                    guest_names.add(alias.asname or alias.name)
                    guest_objects[alias.asname or alias.name] = (module, alias.name)
                    if _private(alias.name):
                        say(node, f"imports the private name {module}.{alias.name}")
                    if (module == "matplotlib" and alias.name == "pyplot") or (
                            module.startswith("matplotlib.pyplot")):
                        say(node, "imports pyplot")
        uses_guest = bool(guest_names)
        # objects made by another library's or vsctl's own callables (a pypdf writer): theirs
        made_elsewhere = {t.id for node in ast.walk(tree) if isinstance(node, ast.Assign)
                          and isinstance(node.value, ast.Call)
                          and _root(node.value) in other_names
                          for t in node.targets if isinstance(t, ast.Name)}
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                bases = [_guest_class(guest_objects, b) for b in node.bases]
                for item in node.body:
                    if isinstance(item, ast.FunctionDef) and _private(item.name) and any(
                            hasattr(b, item.name) for b in bases if b is not None):
                        say(item, f"overrides the private method {item.name} of "
                                  f"{ast.unparse(node.bases[0])}")
            if isinstance(node, ast.Attribute):
                if uses_guest and _private(node.attr) and node.attr not in own:
                    say(node, f"reads the private attribute {node.attr}")
                if node.attr == "__dict__" and uses_guest:
                    say(node, "reaches into an object's __dict__")
            if isinstance(node, ast.Assign | ast.AugAssign | ast.AnnAssign | ast.Delete):
                targets = (node.targets if isinstance(node, ast.Assign | ast.Delete)
                           else [node.target])
                for target in targets:
                    for t in ast.walk(target):
                        if (uses_guest and isinstance(t, ast.Attribute)
                                and _root(t.value) not in ("self", "cls", *made_elsewhere)):
                            say(t, f"assigns the attribute {ast.unparse(t)}")
                        if isinstance(t, ast.Subscript) and "rcParams" in ast.unparse(t.value):
                            say(t, f"assigns {ast.unparse(t)}")
            if isinstance(node, ast.Call):
                func = ast.unparse(node.func)
                if func.endswith("rcParams.update") or func.endswith("rcParams.setdefault"):
                    say(node, f"calls {func}")
                if uses_guest and func in ("setattr", "vars", "delattr"):
                    say(node, f"calls {func}")
                if func in ("matplotlib.use", "mpl.use") or (
                        func == "use" and "use" in guest_names):
                    say(node, "chooses matplotlib's backend")
    return found


def test_vsctl_uses_matplotlib_and_fonttools_through_their_public_api_only():
    assert violations(SOURCE) == []


def test_the_scan_finds_each_kind_of_reaching_in(tmp_path: Path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "bad.py").write_text(
        "import matplotlib as mpl\n"
        "from matplotlib.backends import _backend_pdf_ps\n"
        "from matplotlib import _text_helpers\n"
        "import matplotlib.pyplot as plt\n"
        "from fontTools import subset\n"
        "mpl.rcParams.update({'font.size': 9})\n"
        "mpl.rcParams['pdf.compression'] = 1\n"
        "mpl.use('Agg')\n"
        "subset.Options._drop_tables_default = []\n"
        "from matplotlib.ticker import LogFormatter\n"
        "class Plain(LogFormatter):\n"
        "    def _num_to_string(self, x, vmin, vmax):\n"
        "        return str(x)\n"
        "def f(line, font):\n"
        "    line._vsctl_reference = True\n"
        "    vars(_backend_pdf_ps)['x'] = 1\n"
        "    return line._dash_pattern, font._layout('a')\n", "utf-8")
    (pkg / "good.py").write_text(
        "from matplotlib.figure import Figure\n"
        "class Mine:\n"
        "    def __init__(self):\n"
        "        self._own = Figure()\n"
        "    def show(self, other):\n"
        "        return other._own.get_size_inches()\n", "utf-8")
    got = "\n".join(violations(pkg))
    for what in ("private name matplotlib.backends._backend_pdf_ps",
                 "private name matplotlib._text_helpers", "imports pyplot",
                 "calls mpl.rcParams.update", "assigns mpl.rcParams['pdf.compression']",
                 "chooses matplotlib's backend",
                 "assigns the attribute subset.Options._drop_tables_default",
                 "assigns the attribute line._vsctl_reference", "calls vars",
                 "reads the private attribute _dash_pattern",
                 "reads the private attribute _layout",
                 "overrides the private method _num_to_string of LogFormatter"):
        assert what in got, what
    assert "good.py" not in got


# run in a fresh process: matplotlib's settings (its backend among them) and the font
# subsetter's before and after
# importing every module that draws and drawing a report's pages
UNCHANGED = r"""
import sys
import matplotlib
from fontTools import subset
# (a copy: reading rcParams["backend"] would resolve the backend, importing pyplot)
before = (matplotlib.rcParams.copy(), list(subset.Options._drop_tables_default))
import vsctl.report.pdf, vsctl.report.style, vsctl.report.ticks, vsctl.sweep.summary
from pathlib import Path
import pandas as pd
imported = (matplotlib.rcParams.copy(), list(subset.Options._drop_tables_default))
st = vsctl.report.style
def page(foot):
    fig = st.new_page("page", "a subtitle", foot)
    ax = fig.add_subplot(1, 1, 1)
    st.legend_above(fig, ax.plot([0.0, 1.0], [0.0, 1.0], label="a line"))
    return fig
vsctl.report.pdf.warm_up()
vsctl.report.pdf._draw_pages(Path(sys.argv[1]) / "p.pdf", [("p", page)], "footer")
table = pd.DataFrame({"kp": [1.0, 2.0], "rms": [0.5, 0.4], "error": ["", ""]})
vsctl.sweep.summary.plot_sweep(table, ("rms",), ["kp"], Path(sys.argv[1]) / "s.png")
after = (matplotlib.rcParams.copy(), list(subset.Options._drop_tables_default))
print("imported", imported == before, "drawn", after == before,
      "pyplot", "matplotlib.pyplot" in sys.modules)
"""


def test_importing_and_drawing_leave_matplotlib_as_it_was(tmp_path: Path):
    done = subprocess.run([sys.executable, "-c", UNCHANGED, str(tmp_path)], check=True,
                          capture_output=True, text=True)
    assert done.stdout.split() == ["imported", "True", "drawn", "True", "pyplot", "False"]
    assert (tmp_path / "p.pdf").stat().st_size > 0 and (tmp_path / "s.png").stat().st_size > 0


def test_the_pages_are_drawn_in_the_report_style_and_matplotlib_is_restored_after():
    import matplotlib as mpl

    from vsctl.report import style as st

    before = mpl.rcParams["font.size"]
    with st.report_style():
        fig = st.new_page("t", "", "f")
        ax = fig.add_subplot(1, 1, 1)
        assert mpl.rcParams["pdf.compression"] == st.RC["pdf.compression"]
    assert mpl.rcParams["font.size"] == before
    assert ax.xaxis.label.get_fontsize() == pytest.approx(st.RC["axes.labelsize"])
    assert not ax.spines["top"].get_visible()
