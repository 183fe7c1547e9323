"""The console of copacc's commands: third-party set-up chatter is filtered at its source, nothing else is."""

from __future__ import annotations

import logging
import subprocess
import sys
import warnings

import pytest

from copacc.cli.quiet import DROPPED_MESSAGES, QUIET_LOGGERS, quiet_third_party


def test_the_quiet_loggers_keep_their_warnings_and_drop_only_the_named_lines(caplog: pytest.LogCaptureFixture) -> None:
    quiet_third_party()
    quiet_third_party()                                   # idempotent: one filter per logger
    with caplog.at_level(logging.INFO):
        for name in QUIET_LOGGERS:
            logging.getLogger(name).info("set-up chatter")
            logging.getLogger(name).warning("a real problem")
        pyfunc = logging.getLogger("mlflow.pyfunc")
        pyfunc.info(DROPPED_MESSAGES["mlflow.pyfunc"][0])
        pyfunc.info("another pyfunc line")
    got = [(r.name, r.getMessage()) for r in caplog.records]
    assert got == [*[(n, "a real problem") for n in QUIET_LOGGERS], ("mlflow.pyfunc", "another pyfunc line")]
    assert len(logging.getLogger("mlflow.pyfunc").filters) == 1


def test_logging_a_data_set_with_integer_columns_warns_nothing(tmp_path, monkeypatch) -> None:
    """MLflow's integer-column hint was one ~700-character warning per job of a sweep."""
    import pandas as pd

    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    from copacc import tracking
    frame = pd.DataFrame({"event": [1, 2, 3], "x": [0.1, 0.2, 0.3]})
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with tracking.start_run("quiet"):
            tracking.log_dataset(frame, name="d", digest="0" * 36, source=str(tmp_path), context="training")
    assert not [w for w in seen if "Inferred schema contains integer" in str(w.message)]


def test_numexpr_does_not_announce_its_threads_under_a_command() -> None:
    code = "import copacc.cli, logging; logging.basicConfig(level=logging.INFO); import numexpr"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    assert "NumExpr defaulting" not in r.stderr
    plain = subprocess.run([sys.executable, "-c", code.replace("import copacc.cli, ", "import ")],
                           capture_output=True, text=True, timeout=120, env={"PATH": "/usr/bin:/bin"})
    assert "NumExpr defaulting" in plain.stderr          # without copacc.cli it does: the test can fail
