"""The block writer every page shares (copacc.report.blocks): known answers on small pages."""

from __future__ import annotations

import pytest

from copacc.report.blocks import blocks, fill, headline_markers, replace_block, write_block, write_headline


def test_a_headline_block_is_replaced_in_place_and_the_rest_kept(tmp_path) -> None:
    readme = tmp_path / "README.md"
    start, end = headline_markers("fleet")
    readme.write_text(f"# top\n{start}\nold\n{end}\ntail\n")
    assert write_headline(readme, "fleet", "new table") is True
    assert readme.read_text() == f"# top\n{start}\nnew table\n{end}\ntail\n"
    assert write_headline(tmp_path / "absent.md", "fleet", "x") is False and not (tmp_path / "absent.md").exists()
    assert write_headline(None, "fleet", "x") is False


def test_a_page_without_the_markers_is_an_error_naming_them(tmp_path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("no markers here\n")
    with pytest.raises(ValueError, match="calibration:headline"):
        write_headline(readme, "calibration", "x")
    with pytest.raises(ValueError, match="not found"):
        replace_block("a <!-- /x --> b <!-- x -->", "new", "<!-- x -->", "<!-- /x -->")    # end before start


def test_generated_blocks_round_trip_and_a_missing_one_is_refused(tmp_path) -> None:
    page = tmp_path / "p.md"
    page.write_text("a\n<!-- gen:one -->\n1\n<!-- /gen:one -->\nb\n<!-- gen:two -->\n2\n<!-- /gen:two -->\n")
    write_block(page, "two", "22\n")
    assert blocks(page.read_text()) == {"one": "1", "two": "22"}
    assert fill(page.read_text(), {}) == page.read_text()
    with pytest.raises(ValueError, match="no block <!-- gen:three -->"):
        write_block(page, "three", "3")
