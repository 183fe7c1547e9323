"""``make docs``: rewrite the generated blocks of ``README.md`` and ``docs/*.md`` (:mod:`copacc.report.docs`).

Usage::

    python -m copacc.cli.docs            # from the default twin data set (simulated or reused from the cache)
    python -m copacc.cli.docs --check    # exit 1 if a record departs from what the code computes now
                                         # (beyond the determinism contract) or a block from its record

Each data block's record (its numbers, unrounded) is stored in ``docs/generated/<block>.json`` and the
block is rendered from it; the tests compare pages with records (fast) and records with the code (slow).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

__all__ = ["main", "pages"]

_log = logging.getLogger("copacc.docs")


def pages(root: Path = Path(".")) -> list[Path]:
    """The pages that may hold generated blocks."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def _records(records: dict[str, dict], check: bool) -> tuple[dict[str, dict], int]:
    """Compare each computed data record with the stored one (and, unless ``check``, store the new one).

    Returns the records to render the pages from (``check``: the stored ones) and how many drifted
    beyond the determinism contract."""
    from copacc.report.docs import GENERATORS, read_record, record_differences, write_record
    out, drift = dict(records), 0
    for n, rec in records.items():
        if not GENERATORS[n].data:
            continue
        try:
            stored = read_record(n)
            diffs = record_differences(n, stored, rec)
        except FileNotFoundError:
            stored, diffs = None, [f"{n}: no stored record"]
        drift += bool(diffs)
        for d in diffs[:10]:
            _log.info("%s %s", "differs:" if check else "updated:", d)
        if not check:
            write_record(n, rec)
        elif stored is not None:
            out[n] = stored
    return out, drift


def main(argv: list[str] | None = None) -> int:
    """Command line (see module docstring); returns the number of blocks that changed."""
    ap = argparse.ArgumentParser(description="Regenerate the documentation's generated blocks.")
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from hydra import compose, initialize_config_dir

    from copacc.paths import CONF_DIR
    from copacc.report.docs import blocks, compute, fill, render
    from copacc.run.data import get_eventset
    texts = {p: p.read_text() for p in pages() if p.is_file()}
    names = {n for t in texts.values() for n in blocks(t) if not n.startswith("bench-")}
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["progress=false"])
    es, ds, _ = get_eventset(cfg, quiet=True)
    records, drift = _records(compute(names, ds, es), args.check)
    new = {n: render(n, rec) for n, rec in records.items()}
    changed = 0
    for p, t in texts.items():
        old = blocks(t)
        diff = [n for n in old if n in new and old[n].strip() != new[n].strip()]
        changed += len(diff)
        if diff:
            _log.info("%s: %s %s", p, "differs in" if args.check else "rewrote", ", ".join(diff))
            if not args.check:
                p.write_text(fill(t, new))
    if not args.check:      # the figure of docs/architecture.md, drawn from the source's imports
        from copacc.run.architecture import plot_layers
        plot_layers(Path("docs") / "architecture" / "imports.png")
    if args.check and (changed or drift):
        sys.exit(1)
    _log.info("%d generated block(s) in %d page(s); %d changed, %d record(s) beyond the contract", len(names),
              len(texts), changed, drift)
    return changed


if __name__ == "__main__":
    main()
