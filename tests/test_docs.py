"""The documentation's generated blocks are the rendering of their stored records, and the records are
what the code computes now on the default twin — under the determinism contract (counts and labels
exactly, floats within the block's tolerance, no fingerprint), so the check passes on any CPU."""

from __future__ import annotations

import pytest

from copacc.cli.docs import pages
from copacc.report.docs import GENERATORS, blocks, compute, read_record, record_differences, render
from copacc.report.results import _END, _START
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


DATA_BLOCKS = sorted(n for n in USED if n in GENERATORS and GENERATORS[n].data)


@pytest.mark.parametrize("page", sorted(PAGES))
def test_the_committed_blocks_are_the_rendering_of_their_records(page: str) -> None:
    """Each data block is its stored record rendered by the code now; a code-only block (the import
    table) is computed now. Nothing is simulated: the records are checked against the code below."""
    for name, body in blocks(PAGES[page]).items():
        if name.startswith("bench-"):
            continue
        g = GENERATORS[name]
        rec = read_record(name, ROOT) if g.data else g.compute(None, None)
        assert body.strip() == render(name, rec).strip(), f"{page}: block {name!r} is stale: run make docs"


def test_a_record_that_departs_from_the_code_is_named() -> None:
    """The comparison of the slow test can fail: a count off by one, or a float beyond the tolerance."""
    rec = read_record("twin-counts", ROOT)
    bad = {**rec, "events_by_trip": {**rec["events_by_trip"],
                                     "data": [row[:2] + [row[2] + 1] + row[3:] for row in rec["events_by_trip"]["data"]]}}
    assert record_differences("twin-counts", rec, rec) == []
    assert any("events_by_trip.data[0][2]" in d for d in record_differences("twin-counts", rec, bad))
    run = read_record("paper-run", ROOT)
    off = {"metrics": {**run["metrics"], "test/override/mse": run["metrics"]["test/override/mse"] * 1.02}}
    assert record_differences("paper-run", run, off) and not record_differences(
        "paper-run", run, {"metrics": {**run["metrics"], "test/override/mse": run["metrics"]["test/override/mse"] * 1.002}})


@pytest.mark.slow
def test_the_stored_records_are_what_the_code_computes_now(default_ds, default_es) -> None:
    """On the default twin, every data record the code computes equals the stored one under the contract
    (the docs check of any machine, not only the one that wrote them)."""
    now = compute(set(DATA_BLOCKS), default_ds, default_es[0])
    diffs = [d for n in DATA_BLOCKS for d in record_differences(n, read_record(n, ROOT), now[n])]
    assert not diffs, "stale records (run make docs): " + "; ".join(diffs[:10])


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


def test_the_findings_crossover_block_is_the_crossover_page_s() -> None:
    """The crossover verdicts of docs/findings.md are lines of docs/crossover.md and its figure exists; the
    page's tables agree with the CSV tables written beside it (all three from one run of the command)."""
    import pandas as pd
    start, end = "<!-- crossover:headline -->", "<!-- /crossover:headline -->"
    findings = PAGES["docs/findings.md"]
    block = findings[findings.index(start) + len(start): findings.index(end)]
    page = (ROOT / "docs" / "crossover.md").read_text()
    verdicts = [line for line in block.splitlines() if line.startswith("- latent sd")]
    assert verdicts and all(v in page.splitlines() for v in verdicts)
    assert (ROOT / "docs" / "crossover" / "crossover.png").is_file() and "](crossover/crossover.png)" in block
    est = pd.read_csv(ROOT / "docs" / "crossover" / "estimates.csv")
    for _, r in est.iterrows():
        assert (f"| {r['level']:g} | {r['config']} | {r['n_events']} ({r['n_datasets']}) | {r['mse']:.3f} "
                f"[{r['mse low']:.3f}, {r['mse high']:.3f}] |") in page


def test_the_readme_fits_on_a_page_and_links_the_findings() -> None:
    """What it is, the two commands, the headline table, links for the rest: at most 15 kB. The other
    verdicts live in docs/findings.md, each block there written by its command."""
    readme = PAGES["README.md"]
    assert len(readme.encode()) <= 15_000, len(readme.encode())
    assert "<!-- results:headline -->" in readme and "(docs/findings.md)" in readme
    findings = PAGES["docs/findings.md"]
    for name in ("crossover", "calibration", "personalise", "fleet"):
        assert f"<!-- {name}:headline -->" in findings and f"<!-- {name}:headline -->" not in readme
    assert "](docs/" not in findings                        # its links are relative to docs/
