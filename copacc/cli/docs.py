"""``make docs``: rewrite the generated blocks of ``README.md`` and ``docs/*.md`` (:mod:`copacc.run.docs`).

Usage::

    python -m copacc.cli.docs            # from the default twin data set (simulated or reused from the cache)
    python -m copacc.cli.docs --check    # exit 1 if a block differs from what the code prints now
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


def main(argv: list[str] | None = None) -> int:
    """Command line (see module docstring); returns the number of blocks that changed."""
    ap = argparse.ArgumentParser(description="Regenerate the documentation's generated blocks.")
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from hydra import compose, initialize_config_dir

    from copacc.paths import CONF_DIR
    from copacc.run.data import get_eventset
    from copacc.run.docs import blocks, fill, generate
    texts = {p: p.read_text() for p in pages() if p.is_file()}
    names = {n for t in texts.values() for n in blocks(t)}
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["progress=false"])
    es, ds, _ = get_eventset(cfg, quiet=True)
    new = generate(names, ds, es)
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
    if args.check and changed:
        sys.exit(1)
    _log.info("%d generated block(s) in %d page(s); %d changed", len(names), len(texts), changed)
    return changed


if __name__ == "__main__":
    main()
