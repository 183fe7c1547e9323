"""The calibration page's pieces: the calibration error, the reliability table from a board, the verdict,
the figure; and the committed README block agrees with docs/calibration.md (one run wrote both)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from copacc.evaluate.leaderboard import build_board
from copacc.evaluate.scoring import RELIABILITY_LEVELS, coverage_name
from copacc.report.calibration import _END, _START, calibration_error, plot_reliability, reliability_frame, verdict
from tests.conftest import ROOT


def _board():
    runs = pd.DataFrame({"run_id": ["a", "b", "c"], "config_id": ["A", "B", "C"], "label": ["wide", "good", "none"],
                         "stratum": "s0"})
    base = pd.DataFrame({"repeat": 0, "trip": "t", "event": np.arange(4), "mode": "manual", "mse": 1.0})
    cov = {"wide": lambda q: min(q + 0.08, 1.0), "good": lambda q: q - 0.01}
    preds = {r: base.assign(crps=c, width90=w, **{coverage_name(q): cov[lab](q) for q in RELIABILITY_LEVELS})
             for r, lab, c, w in (("a", "wide", 0.3, 2.0), ("b", "good", 0.2, 1.0))}
    preds["c"] = base
    metrics = ["test/all/crps", "test/all/coverage90", "test/all/width90",
               *(f"test/all/{coverage_name(q)}" for q in RELIABILITY_LEVELS)]
    return build_board(runs, preds, metrics, reference="good", n_boot=50)


def test_calibration_error_is_the_mean_distance_to_the_diagonal() -> None:
    assert calibration_error(pd.Series({0.5: 0.6, 0.9: 0.9})) == pytest.approx(0.05)
    assert np.isnan(calibration_error(pd.Series({0.5: np.nan})))


def test_reliability_verdict_and_figure_from_a_board(tmp_path) -> None:
    b = _board()
    rel = reliability_frame(b)
    assert len(rel) == 3 * len(RELIABILITY_LEVELS)
    assert rel[rel["label"] == "none"]["coverage"].isna().all()
    good = rel[rel["label"] == "good"].set_index("level")["coverage"]
    np.testing.assert_allclose(good.to_numpy(), np.array(RELIABILITY_LEVELS) - 0.01)
    errors = pd.Series({lab: calibration_error(g.set_index("level")["coverage"]) for lab, g in rel.groupby("label")})
    assert errors["good"] == pytest.approx(0.01) and errors["wide"] > errors["good"] and np.isnan(errors["none"])
    text = verdict(b.table, errors)
    assert "Best calibrated: good" in text and "Lowest CRPS: good" in text and "least calibrated is wide" in text
    assert plot_reliability(rel, b.table, tmp_path / "rel.png").is_file()


def test_the_findings_block_is_the_calibration_page_s() -> None:
    findings = (ROOT / "docs" / "findings.md").read_text()
    block = findings[findings.index(_START) + len(_START): findings.index(_END)]
    page = (ROOT / "docs" / "calibration.md").read_text().splitlines()
    verdicts = [line for line in block.splitlines() if line.startswith("**Best calibrated")]
    assert verdicts and all(v in page for v in verdicts)
    assert "](calibration/reliability.png)" in block and (ROOT / "docs" / "calibration" / "reliability.png").is_file()
    board = pd.read_csv(ROOT / "docs" / "calibration" / "board.csv")
    for _, r in board.iterrows():                    # the block's CRPS cells are the page's table's
        assert f"| {r['label']} | {r['test/all/crps']:.4f} [{r['test/all/crps low']:.4f}, " in block
