"""Digests of copacc's own source code, so that cached data can never outlive the code that made it.

The twin's data set cache (:func:`copacc.data.twin.dataset.config_key`) and the EventSet cache
(:func:`copacc.run.data.get_eventset`) are keyed by their configuration *and* by a digest of
the source files that compute them: after a ``git pull`` that changes the simulator or the
builder, the old cache entries are simply not found and the data are made again. A change of a
comment counts as a change (the digest reads bytes, not meaning): a rebuild too many is cheap, a
stale data set is not.

The file sets are :data:`TWIN_SOURCES` and :data:`BUILD_SOURCES`; ``tests/data/test_provenance.py``
checks that every copacc module the simulator or the builder imports lies inside its set.

Examples
--------
>>> d = source_digest(TWIN_SOURCES)
>>> len(d), d == source_digest(TWIN_SOURCES), d == source_digest(BUILD_SOURCES)
(16, True, False)
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from pathlib import Path

__all__ = ["PACKAGE_ROOT", "TWIN_SOURCES", "BUILD_SOURCES", "source_files", "source_digest"]

#: the folder of the ``copacc`` package (the checkout's ``copacc/`` or the installed one).
PACKAGE_ROOT = Path(__file__).resolve().parents[1]

#: what the twin's simulation reads, relative to :data:`PACKAGE_ROOT` (files or folders).
TWIN_SOURCES: tuple[str, ...] = (
    "__init__.py", "locks.py", "resolvers.py", "data/__init__.py", "data/channels.py", "data/provenance.py",
    "data/twin")
#: what an EventSet build reads: the whole data layer (readers, sync, events, features, profiles;
#: the twin's Parquet reader lives in ``data/twin``).
BUILD_SOURCES: tuple[str, ...] = ("__init__.py", "locks.py", "resolvers.py", "data")


def source_files(parts: Iterable[str], root: Path = PACKAGE_ROOT) -> list[Path]:
    """The ``.py`` files of ``parts`` (files, or folders searched recursively), sorted, unique.

    Raises
    ------
    FileNotFoundError
        When a part does not exist under ``root`` (a renamed module must not silently drop out).
    """
    out: set[Path] = set()
    for part in parts:
        p = root / part
        if p.is_dir():
            out.update(q for q in p.rglob("*.py") if "__pycache__" not in q.parts)
        elif p.is_file():
            out.add(p)
        else:
            raise FileNotFoundError(f"source digest: {p} does not exist (update the file set in {__name__})")
    return sorted(out)


def source_digest(parts: Sequence[str], root: Path = PACKAGE_ROOT) -> str:
    """A 16-hex-digit SHA-256 digest over the relative paths and bytes of the source files of ``parts``.

    Reads the files on every call (the data layer is about 300 kB: a few milliseconds).

    Parameters
    ----------
    parts : sequence of str
        Files or folders relative to ``root``.
    root : Path
        The package folder (default: copacc's own).

    Returns
    -------
    str
    """
    root = Path(root)
    h = hashlib.sha256()
    for f in source_files(parts, root):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()[:16]
