"""Same config + seed -> byte-identical files; other seeds differ; batching and workers do not matter."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest

from copacc.data.twin.dataset import cached_dataset, simulate_dataset
from tests.conftest import small_config


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow  # simulates the same twin twice (~1 min): the fast suite stays under 10 minutes
def test_same_seed_gives_byte_identical_files(tmp_path: Path) -> None:
    cfg = small_config(3)
    a = simulate_dataset(cfg, 7, tmp_path / "a", progress=False)
    b = simulate_dataset(cfg, 7, tmp_path / "b", progress=False)
    ha, hb = _hashes(a.root), _hashes(b.root)
    assert any(k.endswith(".mf4") for k in ha) and any(k.endswith(".parquet") for k in ha)
    assert ha == hb
    assert a.fingerprint == b.fingerprint


@pytest.mark.slow  # several simulations: the slow suite
def test_different_seeds_differ(tmp_path: Path) -> None:
    cfg = small_config(3, formats=("parquet",))
    a = simulate_dataset(cfg, 1, tmp_path / "a", progress=False)
    b = simulate_dataset(cfg, 2, tmp_path / "b", progress=False)
    ha, hb = _hashes(a.root), _hashes(b.root)
    logs = [k for k in ha if k.startswith("logs/")]
    assert logs and all(ha[k] != hb[k] for k in logs)
    assert not np.allclose(a.events["t0_s"], b.events["t0_s"])


@pytest.mark.slow  # several simulations: the slow suite
def test_batch_size_workers_and_driver_groups_do_not_change_the_result(tmp_path: Path, monkeypatch) -> None:
    from copacc.data.twin import dataset
    cfg = small_config(4, formats=("parquet",), n_drivers=3)
    small_batches = dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, batch_episodes=5))
    a = simulate_dataset(cfg, 3, tmp_path / "a", n_jobs=1, progress=False)            # one driver per task
    b = simulate_dataset(small_batches, 3, tmp_path / "b", n_jobs=2, progress=False)
    monkeypatch.setattr(dataset, "drivers_per_task", lambda cfg, policy=None: 3)       # all three in one batch
    c = simulate_dataset(cfg, 3, tmp_path / "c", n_jobs=1, progress=False)
    ha, hb, hc = _hashes(a.root), _hashes(b.root), _hashes(c.root)
    for h in (ha, hb, hc):
        h.pop("manifest.json")                         # the manifest records the batch size itself
    assert len([k for k in ha if k.startswith("logs/")]) == 9 and ha == hb == hc


@pytest.mark.slow  # simulates three small twins (~1 min)
def test_cache_is_reused_and_keyed_by_config(tmp_path: Path) -> None:
    cfg = small_config(2, formats=("parquet",))
    a, reused_a = cached_dataset(cfg, 0, tmp_path, progress=False)
    b, reused_b = cached_dataset(cfg, 0, tmp_path, progress=False)
    assert (reused_a, reused_b) == (False, True) and a.root == b.root
    c, reused_c = cached_dataset(cfg, 1, tmp_path, progress=False)
    assert not reused_c and c.root != a.root


@pytest.mark.slow  # several simulations: the slow suite
def test_fleet_of_drivers(tmp_path: Path) -> None:
    cfg = small_config(3, formats=("parquet",), n_drivers=3)
    ds = simulate_dataset(cfg, 0, tmp_path, progress=False)
    assert sorted(ds.trips["driver"].unique()) == ["d000", "d001", "d002"]
    assert len(ds.events) == 27
    drivers = __import__("json").loads((tmp_path / "truth" / "drivers.json").read_text())
    assert drivers["d000"]["trigger_ttc_s"] == cfg.driver.trigger_ttc_s
    assert drivers["d001"]["trigger_ttc_s"] != drivers["d002"]["trigger_ttc_s"]


@pytest.mark.slow
def test_default_dataset_reproduces_across_runs(tmp_path: Path) -> None:
    from copacc.data.twin.config import TwinConfig
    a = simulate_dataset(TwinConfig(), 0, tmp_path / "a", n_jobs=2, progress=False)
    b = simulate_dataset(TwinConfig(), 0, tmp_path / "b", n_jobs=1, progress=False)
    assert _hashes(a.root) == _hashes(b.root)
