"""Marked blocks of a Markdown page, replaced in place: what every page writer and benchmark shares.

Two kinds of marker: generated blocks ``<!-- gen:NAME -->`` … ``<!-- /gen:NAME -->`` (``make docs``
and the benchmarks: :func:`blocks`, :func:`fill`, :func:`write_block`) and a page's headline in the
README, ``<!-- NAME:headline -->`` … ``<!-- /NAME:headline -->`` (:func:`headline_markers`,
:func:`replace_block`, :func:`write_headline`).

Examples
--------
>>> blocks("a <!-- gen:x -->\\nold\\n<!-- /gen:x --> b")
{'x': 'old'}
>>> fill("a <!-- gen:x -->\\nold\\n<!-- /gen:x --> b", {"x": "new"})
'a <!-- gen:x -->\\nnew\\n<!-- /gen:x --> b'
>>> headline_markers("fleet")
('<!-- fleet:headline -->', '<!-- /fleet:headline -->')
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["blocks", "fill", "write_block", "headline_markers", "replace_block", "write_headline", "relink",
           "markdown_table", "FINDINGS"]

_BLOCK = re.compile(r"<!-- gen:([a-z0-9_-]+) -->\n(.*?)\n?<!-- /gen:\1 -->", re.S)


def headline_markers(name: str) -> tuple[str, str]:
    """The start and end markers of page ``name``'s headline block in the README."""
    return f"<!-- {name}:headline -->", f"<!-- /{name}:headline -->"


#: where the pages' headline blocks go: the results table in the README, the other verdicts in docs/findings.md
FINDINGS = Path("docs") / "findings.md"


def relink(block: str, target: Path) -> str:
    """A block written with links from the repository's top (``docs/x.md``, ``conf/…``) for a page in ``docs/``:
    its links made relative to that folder (unchanged for a file at the top, such as the README).

    Examples
    --------
    >>> relink("[a](docs/a.md) ![f](docs/f/x.png) [c](conf/x.yaml) [w](https://x.org)", Path("docs/findings.md"))
    '[a](a.md) ![f](f/x.png) [c](../conf/x.yaml) [w](https://x.org)'
    >>> relink("[a](docs/a.md)", Path("README.md"))
    '[a](docs/a.md)'
    """
    if Path(target).parent.name != "docs":
        return block

    def sub(m: re.Match) -> str:
        pre, path = m.group(1), m.group(2)
        if path.startswith(("http://", "https://", "#", "../", "mailto:")):
            return m.group(0)
        return pre + (path[len("docs/"):] if path.startswith("docs/") else "../" + path)
    return re.sub(r'(\]\(|src=")([^)"\s]+)', sub, block)


def write_headline(readme: Path | None, name: str, block: str) -> bool:
    """Replace page ``name``'s headline block of ``readme`` (the README, or :data:`FINDINGS`) by ``block``,
    its links made relative to that file (:func:`relink`); False (nothing written) when there is no such
    file: a page can be written without it."""
    if readme is None or not Path(readme).is_file():
        return False
    start, end = headline_markers(name)
    Path(readme).write_text(replace_block(Path(readme).read_text(), relink(block, Path(readme)), start, end))
    return True


def replace_block(text: str, block: str, start: str, end: str) -> str:
    """``text`` with what lies between the ``start`` and ``end`` markers replaced by ``block``.

    Examples
    --------
    >>> replace_block("a <!-- x --> old <!-- /x --> b", "new", "<!-- x -->", "<!-- /x -->")
    'a <!-- x -->\\nnew\\n<!-- /x --> b'
    """
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"markers {start!r} ... {end!r} not found")
    return text[: i + len(start)] + "\n" + block.strip("\n") + "\n" + text[j:]


def markdown_table(df: pd.DataFrame, index: bool = True, floatfmt: str = "{:.3g}") -> str:
    """A DataFrame as a Markdown table (floats by ``floatfmt``)."""
    d = df.reset_index() if index else df
    fmt = lambda v: floatfmt.format(v) if isinstance(v, (float, np.floating)) else str(v)
    lines = ["| " + " | ".join(map(str, d.columns)) + " |", "|" + "---|" * len(d.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in d.itertuples(index=False)]
    return "\n".join(lines)


def blocks(text: str) -> dict[str, str]:
    """The generated blocks of a page: name -> content."""
    return {m.group(1): m.group(2) for m in _BLOCK.finditer(text)}


def fill(text: str, contents: Mapping[str, str]) -> str:
    """``text`` with the blocks named in ``contents`` replaced."""
    def sub(m: re.Match) -> str:
        name = m.group(1)
        body = contents.get(name, m.group(2))
        return f"<!-- gen:{name} -->\n{body.strip(chr(10))}\n<!-- /gen:{name} -->"
    return _BLOCK.sub(sub, text)


def write_block(page: Path, name: str, body: str) -> None:
    """Replace the block ``name`` of ``page`` (a benchmark writing its table); the block must exist."""
    text = Path(page).read_text()
    if name not in blocks(text):
        raise ValueError(f"{page}: no block <!-- gen:{name} --> ... <!-- /gen:{name} -->")
    Path(page).write_text(fill(text, {name: body}))
