"""Cache keys follow the code: source digests, and the file sets they cover."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from copacc.data import provenance
from copacc.data.provenance import BUILD_SOURCES, PACKAGE_ROOT, TWIN_SOURCES, source_digest, source_files
from copacc.data.twin import dataset
from copacc.data.twin.config import TwinConfig


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    (root / "data" / "twin").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "data" / "__init__.py").write_text("")
    (root / "data" / "channels.py").write_text("X = 1\n")
    (root / "data" / "twin" / "sim.py").write_text("def f():\n    return 1\n")
    return root


def test_digest_changes_with_a_byte_of_a_file_a_new_file_and_a_rename(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    parts = ("__init__.py", "data/channels.py", "data/twin")
    d0 = source_digest(parts, root)
    assert source_digest(parts, root) == d0 and len(d0) == 16
    (root / "data" / "twin" / "sim.py").write_text("def f():\n    return 2\n")
    d1 = source_digest(parts, root)
    assert d1 != d0
    (root / "data" / "twin" / "new.py").write_text("")
    d2 = source_digest(parts, root)
    assert d2 not in (d0, d1)
    (root / "data" / "twin" / "new.py").rename(root / "data" / "twin" / "renamed.py")
    assert source_digest(parts, root) not in (d0, d1, d2)


def test_digest_ignores_bytecode_and_files_outside_the_set(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    parts = ("data/twin",)
    d0 = source_digest(parts, root)
    (root / "data" / "twin" / "__pycache__").mkdir()
    (root / "data" / "twin" / "__pycache__" / "sim.cpython-311.py").write_text("junk")
    (root / "data" / "channels.py").write_text("X = 2\n")
    assert [p.name for p in source_files(parts, root)] == ["sim.py"]
    assert source_digest(parts, root) == d0


def test_a_missing_part_is_an_error_naming_it(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="gone.py does not exist"):
        source_files(("gone.py",), _tree(tmp_path))


def test_the_shipped_file_sets_exist() -> None:
    assert (PACKAGE_ROOT / "data" / "twin" / "simulate.py") in source_files(TWIN_SOURCES)
    assert (PACKAGE_ROOT / "data" / "build.py") in source_files(BUILD_SOURCES)
    assert (PACKAGE_ROOT / "data" / "build.py") not in source_files(TWIN_SOURCES)


def test_the_twin_cache_key_changes_with_the_simulator_code(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = TwinConfig()
    k0 = dataset.config_key(cfg, 0)
    monkeypatch.setattr(dataset, "source_digest", lambda parts: "0" * 16)
    assert dataset.config_key(cfg, 0) != k0


def test_the_eventset_cache_key_changes_with_the_builder_code(monkeypatch: pytest.MonkeyPatch) -> None:
    from copacc.data.build import BuildConfig
    from copacc.run.data import build_key
    k0 = build_key(BuildConfig())
    monkeypatch.setattr(provenance, "source_digest", lambda parts: "0" * 16)
    assert build_key(BuildConfig()) != k0


_PROBE = r"""
import json, sys
from pathlib import Path
from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import simulate_dataset
out = Path(sys.argv[1])
trips = {"t1": TripConfig("forced_acc", 2), "t2": TripConfig("manual", 2), "t3": TripConfig("shared", 2)}
cfg = TwinConfig(trips=trips, logger=LoggerConfig(formats=["parquet", "mdf4"]))
ds = simulate_dataset(cfg, seed=0, out_dir=out / "twin", progress=False)
twin = sorted(m.__file__ for n, m in list(sys.modules.items()) if n.startswith("copacc") and getattr(m, "__file__", None))
from copacc.data.build import build_eventset
import copacc.data.ingest.readers_can, copacc.data.ingest.readers_mdf, copacc.data.ingest.readers_table
build_eventset(ds.root / "logs", ds.root / "annotations.csv", trips=ds.root / "trips.csv", progress=False)
build = sorted(m.__file__ for n, m in list(sys.modules.items()) if n.startswith("copacc") and getattr(m, "__file__", None))
print(json.dumps({"twin": twin, "build": build}))
"""


@pytest.mark.slow   # subprocesses
def test_every_copacc_module_the_twin_and_the_builder_load_is_in_their_digest(tmp_path: Path) -> None:
    """A simulation and a build in a fresh process: the copacc modules they import must all be covered
    by TWIN_SOURCES / BUILD_SOURCES, else a change to one of them would reuse stale caches."""
    out = subprocess.run([sys.executable, "-c", _PROBE, str(tmp_path)], capture_output=True, text=True, check=True,
                         timeout=300)
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    covered_twin = {str(p) for p in source_files(TWIN_SOURCES)}
    covered_build = {str(p) for p in source_files(BUILD_SOURCES)}
    assert len(loaded["twin"]) >= 8 and len(loaded["build"]) > len(loaded["twin"])
    assert sorted(set(loaded["twin"]) - covered_twin) == []
    assert sorted(set(loaded["build"]) - covered_build) == []
    shutil.rmtree(tmp_path / "twin")


_RACE = r"""
import sys
from pathlib import Path
from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import cached_dataset
trips = {"t1": TripConfig("forced_acc", 2), "t2": TripConfig("manual", 2), "t3": TripConfig("shared", 2)}
ds, reused = cached_dataset(TwinConfig(trips=trips, logger=LoggerConfig(formats=["parquet"])), 0, Path(sys.argv[1]),
                            progress=False)
print(ds.fingerprint, reused)
"""


@pytest.mark.slow   # subprocesses
def test_four_processes_on_one_cold_cache_key_get_one_data_set(tmp_path: Path) -> None:
    """The cold-cache race of a parallel sweep: one process simulates, the others wait and reuse it."""
    procs = [subprocess.Popen([sys.executable, "-c", _RACE, str(tmp_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-2000:] for _, e in outs]
    lines = [o.strip().split() for o, _ in outs]
    assert len({fp for fp, _ in lines}) == 1 and sorted(r for _, r in lines) == ["False", "True", "True", "True"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp")] == []
    assert len(list(tmp_path.glob("twin-*/manifest.json"))) == 1
