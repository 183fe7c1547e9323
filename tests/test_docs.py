"""The documentation's generated blocks equal what the code prints now, on the default data."""

from __future__ import annotations

import pytest

from copacc.cli.docs import pages
from copacc.run.docs import GENERATORS, blocks, generate
from copacc.run.results import _END, _START
from tests.conftest import ROOT

PAGES = {p.relative_to(ROOT).as_posix(): p.read_text() for p in pages(ROOT) if p.is_file()}
USED = sorted({n for t in PAGES.values() for n in blocks(t)})


def test_every_block_has_a_generator_and_every_generator_is_used() -> None:
    made = {n for n in USED if not n.startswith("bench-")}
    assert made and made <= set(GENERATORS)
    assert set(GENERATORS) <= made, "a generator no page uses"


def test_every_benchmark_block_names_the_command_that_writes_it() -> None:
    for page, text in PAGES.items():
        for name, body in blocks(text).items():
            if name.startswith("bench-"):
                assert "`python benchmarks/bench_" in body, f"{page}: block {name!r} does not name its benchmark"


@pytest.fixture(scope="module")
def generated(default_ds, default_es):
    return generate(set(USED), default_ds, default_es[0])


@pytest.mark.parametrize("page", sorted(PAGES))
def test_the_committed_blocks_are_what_the_code_prints(page: str, generated) -> None:
    for name, body in blocks(PAGES[page]).items():
        if name.startswith("bench-"):
            continue
        assert body.strip() == generated[name].strip(), f"{page}: block {name!r} is stale: run make docs"


def _table(text: str) -> dict[tuple[str, str], str]:
    """The first Markdown table of ``text`` as {(row label, column header): cell}."""
    all_lines = text.splitlines()
    start = next(i for i, line in enumerate(all_lines) if line.startswith("| "))
    end = next((i for i in range(start, len(all_lines)) if not all_lines[i].startswith("|")), len(all_lines))
    lines = all_lines[start:end]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    return {(cells[0], h): c for line in lines[1:] if not line.startswith("|---")
            for cells in [[c.strip() for c in line.strip("|").split("|")]] for h, c in zip(head, cells)}


def test_the_readme_results_table_is_the_one_of_the_results_page() -> None:
    readme = PAGES["README.md"]
    head = _table(readme[readme.index(_START) + len(_START): readme.index(_END)])
    page = _table(PAGES["docs/results.md"])
    assert head and all(page.get(k) == v for k, v in head.items() if not k[1].startswith("Δ"))


def test_the_readme_crossover_block_is_the_crossover_page_s() -> None:
    """The README's crossover verdicts are lines of docs/crossover.md and its figure exists; the page's
    tables agree with the CSV tables written beside it (all three from one run of the command)."""
    import pandas as pd
    start, end = "<!-- crossover:headline -->", "<!-- /crossover:headline -->"
    readme = PAGES["README.md"]
    block = readme[readme.index(start) + len(start): readme.index(end)]
    page = (ROOT / "docs" / "crossover.md").read_text()
    verdicts = [line for line in block.splitlines() if line.startswith("- latent sd")]
    assert verdicts and all(v in page.splitlines() for v in verdicts)
    assert (ROOT / "docs" / "crossover" / "crossover.png").is_file() and "docs/crossover/crossover.png" in block
    est = pd.read_csv(ROOT / "docs" / "crossover" / "estimates.csv")
    for _, r in est.iterrows():
        assert (f"| {r['level']:g} | {r['config']} | {r['n_events']} ({r['n_datasets']}) | {r['mse']:.3f} "
                f"[{r['mse low']:.3f}, {r['mse high']:.3f}] |") in page
