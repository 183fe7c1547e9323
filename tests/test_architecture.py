"""The layers hold: no package imports one above it (so nothing in the library imports copacc.cli), the
count of imports is read from the source, and docs/architecture.md shows the figure it draws."""

from __future__ import annotations

import textwrap

import pytest

from copacc.run import architecture, code_sizes
from tests.conftest import ROOT


def test_no_package_imports_a_layer_above_its_own() -> None:
    assert architecture.upward_imports() == []
    g = architecture.import_graph()
    assert g["cli"].sum() == 0                     # the library never imports the command line
    assert g.loc["cli", "run"] > 0 and g.loc["run", "tracking"] > 0


def test_an_upward_import_is_found(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run module that imports the CLI (the import issue 16 found) is reported, by module."""
    pkg = tmp_path / "copacc"
    for sub in ("cli", "run", "zoo"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "run" / "task.py").write_text(textwrap.dedent("""
        def f():
            from copacc.cli.train import main
            from copacc import zoo
    """))
    monkeypatch.setattr(architecture, "_root", lambda: pkg)
    assert architecture.upward_imports() == ["copacc.run.task imports copacc.cli.train"]
    assert architecture.import_graph().loc["run", "zoo"] == 1


def test_the_architecture_page_shows_the_drawn_figure() -> None:
    page = (ROOT / "docs" / "architecture.md").read_text()
    assert "](architecture/imports.png)" in page
    assert (ROOT / "docs" / "architecture" / "imports.png").is_file()
    assert (ROOT / "docs" / "architecture" / "imports.svg").is_file()


def test_every_package_has_a_layer_and_a_role() -> None:
    """A new package (copacc/<name>/) must be placed in a layer and described before the layer table can
    be generated."""
    packages = {p.name for p in (ROOT / "copacc").iterdir() if (p / "__init__.py").is_file()} - {"conf"}
    placed = {p for layer in architecture.LAYERS for p in layer}
    assert packages | {"core"} == placed == set(architecture.ROLES)


def test_nothing_is_over_the_size_limits_without_a_reason() -> None:
    assert code_sizes.unexplained() == [], "give a reason in copacc.run.code_sizes.OVER_LIMIT, or split it"
    assert code_sizes.stale_reasons() == [], "back under the limit: remove its entry from OVER_LIMIT"


def test_an_oversized_function_is_found_by_its_qualified_name(tmp_path) -> None:
    pkg = tmp_path / "copacc"
    (pkg / "run").mkdir(parents=True)
    body = "\n".join(f"        x{i} = {i}" for i in range(code_sizes.FUNCTION_LINES))
    doc = "\n".join(["        \"\"\"A long docstring: not code, not counted."] + ["        text"] * 100 + ["        \"\"\""])
    (pkg / "run" / "task.py").write_text(f"class A:\n    def long(self):\n{body}\n\n    def short(self):\n{doc}\n"
                                         "        pass\n")
    o = code_sizes.over_limit(pkg, reasons={})
    assert list(o["name"]) == ["run/task.py::A.long"] and list(o["lines"]) == [code_sizes.FUNCTION_LINES + 1]
    assert code_sizes.unexplained(pkg, reasons={}) == [f"run/task.py::A.long: {code_sizes.FUNCTION_LINES + 1} "
                                                        f"lines (limit {code_sizes.FUNCTION_LINES})"]
    reasons = {"run/task.py::A.long": "a reason", "run/gone.py": "split long ago"}
    assert code_sizes.unexplained(pkg, reasons) == [] and code_sizes.stale_reasons(pkg, reasons) == ["run/gone.py"]
