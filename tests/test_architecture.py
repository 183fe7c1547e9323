"""The layers hold: no package imports one above it (so nothing in the library imports copacc.cli), the
count of imports is read from the source, and docs/architecture.md shows the figure it draws."""

from __future__ import annotations

import textwrap

import pytest

from copacc.run import architecture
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
