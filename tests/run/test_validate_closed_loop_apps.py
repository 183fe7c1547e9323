"""The validation and closed-loop tasks end to end on a small twin, and their errors on bad set-ups."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from copacc.data.eventset import EventSet

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["twin.trips.trip1.n_events=14", "twin.trips.trip2.n_events=14", "twin.trips.trip3.n_events=16",
         "twin.logger.formats=[parquet]", "twin.logger.write_truth_state=false", "model=ridge",
         "validate.baselines=[mean]", "validate.rule_quantile=0.0", "validate.n_boot=50",
         "closed_loop.baselines=[mean]", "closed_loop.n_folds=2", "closed_loop.n_boot=50", "n_jobs=1", "progress=false"]


def _cfg(tmp_path: Path, *over: str) -> DictConfig:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="validate", overrides=[f"cache_dir={tmp_path / 'cache'}", "experiment_name=t", *over])


@pytest.mark.slow  # simulates a small twin data set and re-runs its shared trip under six controllers
def test_validation_and_closed_loop_log_their_metrics(tmp_path: Path, store: Path) -> None:
    import mlflow

    from copacc import tracking
    from copacc.run.closed_loop import run_closed_loop
    from copacc.run.validate import run_validation
    cfg = _cfg(tmp_path, *SMALL)
    v = run_validation(cfg, tmp_path / "run")
    m = v.metrics
    assert m["validate/rule/n_selected"] >= 2 and m["validate/override/n_events"] >= 2
    for key in ("validate/baseline/peak_accel", "validate/predicted/wasserstein_velocity_gained",
                "validate/predicted/ks_max_jerk_hi", "validate/truth/acc/mae", "validate/truth/ridge/mae",
                "validate/truth/mean/dtw", "validate/truth/ridge/mae_ratio_to_acc"):
        assert np.isfinite(m[key]), key
    c = run_closed_loop(cfg, tmp_path / "run")
    assert c.controllers == ["generic", "ridge", "mean", "oracle", "generic_assist", "ridge_assist",
                             "mean_assist", "oracle_assist"]
    assert c.metrics["closed_loop/check/generic_reproduces_trip"] == 1.0
    assert c.metrics["closed_loop/generic/n_overtakes"] == 16
    for ctrl in c.controllers:
        assert c.metrics[f"closed_loop/{ctrl}/collisions"] == 0, ctrl
        assert c.metrics[f"closed_loop/{ctrl}/limit_violations"] == 0, ctrl
    tracking.setup("t")
    logged = mlflow.get_run(c.run_id).data.metrics
    assert logged["closed_loop/oracle_assist/override_rate"] == pytest.approx(c.metrics["closed_loop/oracle_assist/override_rate"])
    client = mlflow.MlflowClient()
    assert {"figures", "tables", "potential_override_rule.txt"} <= {a.path for a in client.list_artifacts(v.run_id)}
    tables = {a.path for a in client.list_artifacts(v.run_id, "tables")}
    assert {"tables/validate_events.csv", "tables/validate_truth.csv", "tables/validate_pairs.csv"} <= tables
    assert "tables/closed_loop_episodes.csv" in {a.path for a in client.list_artifacts(c.run_id, "tables")}


def test_closed_loop_refuses_logs_or_a_prebuilt_eventset(tmp_path: Path) -> None:
    from copacc.run.closed_loop import run_closed_loop
    es_dir = tmp_path / "es"
    es_dir.mkdir()
    with pytest.raises(ValueError, match="closed_loop needs the digital twin.*'logs' / 'eventset'"):
        run_closed_loop(_cfg(tmp_path, f"eventset={es_dir}"))


def test_validation_says_what_the_eventset_lacks(tmp_path: Path, store: Path) -> None:
    from copacc.run.validate import run_validation
    n = 12
    es = EventSet.from_arrays(contexts=np.random.default_rng(0).normal(size=(n, 11)), profiles=np.zeros((n, 5)),
                              durations_s=np.ones(n) * 10, mode=["manual"] * 6 + ["override"] * 6, trip=["t"] * n,
                              driver=["d"] * n, event=np.arange(n), t0=np.zeros(n), t_end=np.ones(n) * 10)
    es.save(tmp_path / "es")
    with pytest.raises(ValueError, match=r"needs >= 2 forced_acc events.*has 0"):
        run_validation(_cfg(tmp_path, f"eventset={tmp_path / 'es'}", "model=ridge"))
