"""The leaderboard groups runs by configuration without the seed, and refuses runs on different data."""

from __future__ import annotations

import pandas as pd
import pytest

from copacc.cli.leaderboard import board, config_key


def _runs(fps: list[str]) -> pd.DataFrame:
    return pd.DataFrame({
        "status": ["FINISHED", "FINISHED", "FINISHED", "FINISHED", "FAILED"],
        "tags.dataset_fingerprint": fps,
        "tags.job_overrides": ["x=1 model=a seed=0", "x=1 model=a seed=1", "x=1 model=b seed=0",
                               "x=1 model=b seed=1", "x=1 model=c seed=0"],
        "params.seed": ["0", "1", "0", "1", "0"],
        "metrics.test/all/mse": [1.0, 3.0, 0.5, 0.7, 0.0],
        "metrics.test/all/pearson": [0.5, 0.7, 0.9, 0.9, 1.0],
    })


def test_groups_over_seeds_sorted_best_first_and_failed_runs_excluded() -> None:
    tab = board(_runs(["f0", "f1", "f0", "f1", "f0"]), ["test/all/mse", "test/all/pearson"])
    assert tab["config"].tolist() == ["model=b", "model=a"]          # the shared x=1 is dropped; c FAILED
    assert tab.loc[0, "test/all/mse mean"] == pytest.approx(0.6)
    assert tab.loc[1, "test/all/mse sd"] == pytest.approx(2 ** 0.5)
    assert tab["n"].tolist() == [2, 2]
    by_r = board(_runs(["f0", "f1", "f0", "f1", "f0"]), ["test/all/pearson"])
    assert by_r["config"].tolist() == ["model=b", "model=a"]        # higher is better for Pearson r


def test_refuses_configurations_evaluated_on_different_data() -> None:
    with pytest.raises(ValueError, match=r"different data sets .* seed\(s\) \['1'\]"):
        board(_runs(["f0", "f1", "f0", "f2", "f0"]), ["test/all/mse"])


def test_marks_configurations_with_failed_seeds() -> None:
    runs = _runs(["f0", "f1", "f0", "f1", "f0"])
    runs.loc[1, "status"] = "FAILED"
    tab = board(runs, ["test/all/mse"]).set_index("config")
    assert tab.loc["model=a", "n"] == 1 and not tab.loc["model=a", "complete"] and tab.loc["model=b", "complete"]
    runs.loc[1, "metrics.test/all/mse"] = 0.0              # model=a's remaining seed now has the best mean
    runs.loc[0, "metrics.test/all/mse"] = 0.1
    assert board(runs, ["test/all/mse"])["config"].tolist() == ["model=b", "model=a"]   # incomplete ranks last


def test_config_key_without_overrides_uses_the_hydra_choices() -> None:
    row = pd.Series({"tags.choice.model": "hybrid", "tags.choice.model/decoder": "none", "tags.family": "X"})
    assert config_key(row) == "model=hybrid model/decoder=none"
    assert config_key(pd.Series({"tags.job_overrides": "seed=3"})) == "(defaults)"
