"""From a tracked run to a deployable model: the export task and app, the registry (train
``register=true``), the leaderboard's champion alias, and the self-contained ONNX model of the run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from copacc.data.eventset import EventSet

ROOT = Path(__file__).resolve().parents[2]


def synthetic_eventset(folder: Path, n: int = 60, L: int = 30, seed: int = 0) -> EventSet:
    """A saved EventSet whose profiles follow the contexts (so that ridge beats the mean)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 11))
    tau = np.linspace(0, 1, L)
    A = (1.0 + 0.5 * X[:, :1]) * np.sin(np.pi * tau) + 0.3 * X[:, 1:2] * tau + 0.05 * rng.normal(size=(n, L))
    mode = np.where(np.arange(n) % 3 == 0, "override", "manual")
    es = EventSet.from_arrays(contexts=X, profiles=A, durations_s=np.full(n, 8.0), mode=mode,
                              trip=[f"trip{i % 4}" for i in range(n)], driver=["d000"] * n, event=np.arange(n),
                              t0=np.arange(n) * 60.0, t_end=np.arange(n) * 60.0 + 8.0)
    es.save(folder)
    return es


def _train(tmp: Path, es_dir: Path, model: str, *over: str):
    from copacc.run.train import fit_and_log
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("predict", overrides=[f"eventset={es_dir}", "experiment_name=t", "progress=false",
                                           f"model={model}", *over])
    return fit_and_log(cfg, tmp / "run", label=model)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory, empty_db: Path):
    """One store for the module: a ridge run trained with register=true on a synthetic EventSet."""
    import shutil

    import mlflow
    tmp = tmp_path_factory.mktemp("export")
    (tmp / "mlruns").mkdir()
    shutil.copy(empty_db, tmp / "mlruns" / "mlflow.db")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
        mp.delenv("MLFLOW_TRACKING_URI", raising=False)
        es = synthetic_eventset(tmp / "es")
        yield tmp, es, _train(tmp, tmp / "es", "ridge", "register=true")
        mlflow.set_tracking_uri(None)


@pytest.mark.slow  # trains on a synthetic EventSet and logs to a store (~1 min for the module)
def test_export_writes_a_checked_graph_a_card_and_a_self_contained_model(trained) -> None:
    import mlflow

    from copacc import tracking
    from copacc.export.runtime import OnnxProfilePredictor
    from copacc.run.export import export_run
    tmp, es, run = trained
    ended = tracking.find_run(run.run_id).info.end_time
    out = export_run(run.run_id, out_dir=tmp / "models")
    assert out.folder == tmp / "models" / f"ridge-{run.run_id[:8]}"
    assert {p.name for p in out.folder.iterdir()} == {"model.onnx", "model_card.md", "model_card.json"}
    card = json.loads((out.folder / "model_card.json").read_text())
    assert card["data"]["eventset_fingerprint"] == es.fingerprint and card["data"]["n_events"] == es.n == 60
    assert [f["name"] for f in card["input"]["features"]] == list(es.feature_names)
    assert card["input"]["features"][0]["unit"] and card["output"]["shape"] == ["N", 30]
    assert card["metrics"]["test/override/mse"] == pytest.approx(run.metrics["test/override/mse"])
    assert card["check"]["n_events_checked"] == 60 and out.max_abs_diff_mps2 < 1e-9
    # the written graph is the model: same profiles as the run's logged Python model
    model = tracking.unwrap_predictor(tracking.load_predictor(f"runs:/{run.run_id}/model"))
    fast = OnnxProfilePredictor(out.folder / "model.onnx")
    np.testing.assert_allclose(fast.predict(es.contexts), model.predict(es.contexts), atol=1e-12)
    # logged to the run, which stays FINISHED: the check as metrics, the card, the onnx-flavour model
    r = tracking.find_run(run.run_id)
    assert r.info.status == "FINISHED" and r.data.metrics["export/n_events_checked"] == 60
    assert r.info.end_time == ended               # its duration in the UI is still its training's
    assert {"export/model_card.md", "export/model_card.json"} <= set(tracking.list_artifacts(run.run_id, "export"))
    loaded = mlflow.pyfunc.load_model(out.onnx_model_uri)
    np.testing.assert_allclose(loaded.predict({"contexts": es.contexts[:5]})["profiles"],
                               model.predict(es.contexts[:5]), atol=1e-12)
    assert "onnx" in loaded.metadata.flavors and "python_function" in loaded.metadata.flavors
    # the onnx model's own requirements: no copacc, scikit-learn or torch
    local = Path(mlflow.artifacts.download_artifacts(out.onnx_model_uri, dst_path=str(tmp / "req")))
    reqs = (local / "requirements.txt").read_text().split()
    assert sorted(r.split("==")[0] for r in reqs) == ["mlflow", "numpy", "onnx", "onnxruntime", "pandas"]


@pytest.mark.slow  # trains on a synthetic EventSet and logs to a store (~1 min for the module)
def test_the_predict_app_scores_a_drive_with_the_exported_model(trained) -> None:
    """models:/<onnx model id> through copacc.cli.predict: the same profiles and metrics as the pickled model."""
    from copacc.run.export import export_run
    from copacc.run.predict import run_prediction
    tmp, es, run = trained
    new = synthetic_eventset(tmp / "new-drive", seed=7)
    onnx_uri = export_run(run.run_id, out_dir=tmp / "models-predict").onnx_model_uri
    outs = []
    for uri in (onnx_uri, f"runs:/{run.run_id}/model"):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose("predict", overrides=[f"eventset={tmp / 'new-drive'}", f"predict.model={uri}",
                                               "progress=false"])
        outs.append(run_prediction(cfg, tmp / f"pred-{len(outs)}"))
    a, b = outs
    assert a.metrics["predict/all/n_events"] == b.metrics["predict/all/n_events"] == new.n
    for k, v in b.metrics.items():
        assert a.metrics[k] == pytest.approx(v, abs=1e-12), k


@pytest.mark.slow  # trains on a synthetic EventSet and logs to a store (~1 min for the module)
def test_export_refuses_a_graph_that_differs_from_the_model(trained, monkeypatch) -> None:
    """The check is real: a graph of another model is caught on the run's events and nothing is written."""
    from copacc.export import onnx_export
    from copacc.run.export import export_run
    from copacc.zoo.end_to_end import MeanProfile
    tmp, es, run = trained
    tmp = tmp / "refused"
    real = onnx_export.to_onnx
    monkeypatch.setattr(onnx_export, "to_onnx", lambda m: real(MeanProfile().fit(es.contexts, es.profiles)))
    with pytest.raises(RuntimeError, match="differs from the Python model by up to"):
        export_run(run.run_id, out_dir=tmp / "models", log=False)
    assert not (tmp / "models").exists()


def test_export_names_the_bad_key_or_run(store: Path) -> None:
    from copacc.run.export import export_run
    for kw, msg in (({"run_id": None}, "config key 'run_id'"), ({"run_id": "0123abc"}, "run_id=0123abc: no such run"),
                    ({"run_id": "x", "fmt": "tflite"}, "config key 'format'")):
        with pytest.raises(ValueError, match=msg):
            export_run(**kw)


@pytest.mark.slow  # one app process (~20 s of imports)
def test_the_export_app_ends_bad_input_with_status_2(tmp_path: Path, store: Path) -> None:
    import os
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "copacc.cli.export", "run_id=0123abc", f"hydra.run.dir={tmp_path}/h"],
                       cwd=tmp_path, capture_output=True, text=True, env={**os.environ, "COPACC_MLRUNS": str(store)},
                       timeout=300)
    assert r.returncode == 2 and "run_id=0123abc: no such run" in r.stderr + r.stdout, r.stderr[-2000:]


@pytest.mark.slow  # trains on a synthetic EventSet and logs to a store (~1 min for the module)
def test_train_registers_and_the_alias_loads_the_same_model(trained) -> None:
    from copacc import tracking
    tmp, es, run = trained
    versions = tracking.model_versions("copacc-ridge")
    assert [str(v.version) for v in versions] == ["1"]
    tags = versions[0].tags
    assert tags["dataset_fingerprint"] == es.fingerprint and tags["source_run_id"] == run.run_id
    assert float(tags["metric.test/override/mse"]) == pytest.approx(run.metrics["test/override/mse"], rel=1e-5)
    assert tracking.find_run(run.run_id).data.tags["registered_model"] == "copacc-ridge/1"
    tracking.set_alias("copacc-ridge", "champion", "1")
    by_alias = tracking.load_predictor("models:/copacc-ridge@champion")      # the integrity check resolves the alias
    by_run = tracking.load_predictor(f"runs:/{run.run_id}/model")
    np.testing.assert_array_equal(by_alias.predict(es.contexts), by_run.predict(es.contexts))
    # a reused run is registered once: training again with register=true adds no version
    again = _train(tmp, tmp / "es", "ridge", "register=true")
    assert again.reused and [str(v.version) for v in tracking.model_versions("copacc-ridge")] == ["1"]


@pytest.mark.slow  # trains on a synthetic EventSet and logs to a store (~1 min for the module)
def test_the_leaderboards_champion_is_its_best_configuration(trained) -> None:
    from copacc import tracking
    from copacc.run.champion import promote_champion
    from copacc.run.leaderboard import make_board, select_runs
    tmp, es, ridge = trained
    mean = _train(tmp, tmp / "es", "mean")
    sel = select_runs("t", "all")
    board = make_board(sel, ["test/override/mse"])
    champ = promote_champion(board, sel, "t")
    assert champ.run_id == ridge.run_id and champ.label == "ridge" and champ.uri == "models:/copacc-t@champion"
    assert champ.value == pytest.approx(float(board.table.set_index("label").loc["ridge", "test/override/mse"]))
    # the registered run's own number beside the configuration's, each said for what it is
    assert champ.n_runs == 1 and champ.run_value == pytest.approx(ridge.metrics["test/override/mse"])
    assert champ.line.startswith(f"champion: ridge — test/override/mse = {champ.value:.4g} on the leaderboard "
                                 f"(its one run); registered run {ridge.run_id} as copacc-t version ")
    two = type(champ)(**{**champ.__dict__, "n_runs": 2, "value": 0.1665, "run_value": 0.1171})
    assert "= 0.1665 on the leaderboard (mean of its 2 runs)" in two.line and "own test/override/mse = 0.1171" in two.line
    mv = tracking.alias_version("copacc-t", "champion")
    assert str(mv.version) == champ.version and mv.tags["config_label"] == "ridge"
    loaded = tracking.load_predictor(champ.uri)
    np.testing.assert_array_equal(loaded.predict(es.contexts),
                                  tracking.load_predictor(f"runs:/{ridge.run_id}/model").predict(es.contexts))
    assert mean.run_id != champ.run_id
    # the command line: a second promotion is a new version, and the alias moves to it
    from copacc.cli.leaderboard import main
    main(["--experiment", "t", "--parent", "all", "--metrics", "test/override/mse", "--champion",
          "--out", str(tmp / "board")])
    assert str(tracking.alias_version("copacc-t", "champion").version) == str(int(champ.version) + 1)
    with pytest.raises(SystemExit, match="no ranks for 'test/all/nope'"):
        main(["--experiment", "t", "--parent", "all", "--metrics", "test/override/mse", "--champion",
              "--champion-metric", "test/all/nope", "--out", str(tmp / "board")])


_FRESH_SCRIPT = """
import importlib.util, sys
import numpy as np
import mlflow.pyfunc
for mod in ("copacc", "torch"):          # (full MLflow itself brings scikit-learn)
    assert importlib.util.find_spec(mod) is None, mod + " is importable in the fresh venv"
model = mlflow.pyfunc.load_model(sys.argv[1])
out = model.predict({"contexts": np.load(sys.argv[2])})
np.save(sys.argv[3], out["profiles"])
"""


@pytest.mark.slow  # a new venv and a pip install of the model's requirements (~1-3 min)
def test_the_exported_model_loads_in_a_fresh_venv_without_copacc(trained) -> None:
    """The run's onnx model with only its own requirements.txt installed: same profiles as the Python model."""
    import subprocess
    import sys

    import mlflow

    from copacc import tracking
    from copacc.run.export import export_run
    tmp, es, run = trained
    out = export_run(run.run_id, out_dir=tmp / "models-fresh")
    local = Path(mlflow.artifacts.download_artifacts(out.onnx_model_uri, dst_path=str(tmp / "fresh-model")))
    venv = tmp / "fresh-venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", "-r", str(local / "requirements.txt")],
                         capture_output=True, text=True, timeout=1800)
    assert pip.returncode == 0, pip.stderr[-3000:]
    np.save(tmp / "X.npy", es.contexts)
    script = tmp / "load.py"
    script.write_text(_FRESH_SCRIPT)
    r = subprocess.run([str(venv / "bin" / "python"), str(script), str(local), str(tmp / "X.npy"), str(tmp / "Y.npy")],
                       capture_output=True, text=True, timeout=600, cwd=tmp)
    assert r.returncode == 0, r.stderr[-3000:]
    model = tracking.unwrap_predictor(tracking.load_predictor(f"runs:/{run.run_id}/model"))
    np.testing.assert_allclose(np.load(tmp / "Y.npy"), model.predict(es.contexts), atol=1e-12)
