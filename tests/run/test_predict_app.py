"""``copacc.cli.predict``: a logged model's profiles for every event of a new drive, scored where the drive
has the driver's own profiles, and its errors on a model or an EventSet that do not fit.

Fast tests log small models into a temporary store by hand (with the tags the train app sets); the slow
ones train with the train app on one twin seed and predict another seed and the comma2k19 RAV4 minute.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from copacc.data.eventset import EventSet
from copacc.data.features import FEATURE_NAMES
from copacc.evaluate.metrics import PROFILE_METRICS, profile_metrics
from copacc.run.predict import PredictConfig, PredictError, run_prediction
from tests.conftest import ROOT
from tests.data.ingest.conftest import require_path, shared_data_path

L = 20
#: a small twin for the app tests (as the validation tests use): 14 forced-ACC, 14 manual, 16 shared events
TWIN = ["twin.trips.trip1.n_events=14", "twin.trips.trip2.n_events=14", "twin.trips.trip3.n_events=16",
        "twin.logger.formats=[parquet]", "twin.logger.write_truth_state=false", "n_jobs=1", "progress=false"]


def _cfg(tmp_path: Path, *over: str) -> DictConfig:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="predict", overrides=[f"cache_dir={tmp_path / 'cache'}", "n_examples=3", *over])


def _eventset(n: int, seed: int, modes: list[str] | None = None, names: tuple[str, ...] = FEATURE_NAMES,
              profile_points: int = L, windows: tuple[int, int] | None = None) -> EventSet:
    """Contexts and profiles that depend on them (a ridge fits them well, not exactly)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, len(names)))
    tau = np.linspace(0, 1, profile_points)
    A = 0.5 + 0.3 * X[:, :1] * np.sin(np.pi * tau) + 0.1 * X[:, 1:2] * tau + 0.02 * rng.normal(size=(n, profile_points))
    modes = modes or ["manual", "override", "forced_acc", "accepted_acc"]
    kw = {}
    if windows is not None:
        kw = {"windows": rng.normal(size=(n, *windows)).astype(np.float32),
              "window_channels": tuple(f"ch{i}" for i in range(windows[0]))}
    return EventSet.from_arrays(contexts=X, profiles=A, durations_s=rng.uniform(5, 15, n),
                                mode=[modes[i % len(modes)] for i in range(n)], trip=[f"trip{i % 2}" for i in range(n)],
                                driver=["d0"] * n, event=np.arange(n), t0=np.arange(n) * 100.0,
                                t_end=np.arange(n) * 100.0 + 10, feature_names=names, **kw)


def _log_model(predictor: object, X_example: np.ndarray, train_dir: Path | None = None, train: EventSet | None = None) -> str:
    """Log ``predictor`` as the train app does (its run tagged with the training EventSet); returns runs:/…/model."""
    from copacc import tracking
    tags = {} if train is None else {"eventset": str(train_dir), tracking.TAG_FINGERPRINT: train.fingerprint}
    with tracking.start_run("train", tags=tags) as run:
        tracking.log_params({"protocol": {"train_modes": ["manual", "override"]}})
        tracking.log_predictor(predictor, input_example=X_example[:2])
        return f"runs:/{run.info.run_id}/model"


@pytest.fixture
def ridge(tmp_path: Path, store: Path) -> tuple[str, object, EventSet]:
    """A ridge fitted on the driver modes of one synthetic EventSet, logged; (URI, model, training EventSet)."""
    from copacc.zoo.end_to_end import RidgeProfile
    train = _eventset(80, seed=0)
    train.save(tmp_path / "train_es")
    rows = np.isin(train.mode, ["manual", "override"])
    model = RidgeProfile(alpha=1.0).fit(train.contexts[rows], train.profiles[rows])
    return _log_model(model, train.contexts, tmp_path / "train_es", train), model, train


def test_the_predict_group_holds_exactly_the_settings_and_their_defaults() -> None:
    import yaml
    from hydra.utils import instantiate
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="predict")
    assert instantiate(cfg.predict) == PredictConfig()
    keys = set(yaml.safe_load((ROOT / "conf" / "predict" / "default.yaml").read_text())) - {"_target_", "_convert_"}
    assert keys == {f.name for f in dataclasses.fields(PredictConfig)}


@pytest.mark.parametrize("over, message", [
    ("predict.model_sha256=abc", "config key 'predict.model_sha256': expected 64 lower-case hex digits"),
    ("predict.verify=maybe", "config key 'predict.verify': expected true or false, got 'maybe'"),
    ("predict.experiment=''", "config key 'predict.experiment': expected an MLflow experiment name"),
])
def test_a_bad_setting_is_an_error_naming_its_key(tmp_path: Path, over: str, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        run_prediction(_cfg(tmp_path, "predict.model=runs:/x/model", over))


def test_a_new_drive_is_predicted_and_its_driver_modes_scored(tmp_path: Path, ridge) -> None:
    import mlflow
    import pyarrow.parquet as pq

    from copacc import tracking
    uri, model, _ = ridge
    new = _eventset(30, seed=1)
    new.save(tmp_path / "new_es")
    out = run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'new_es'}", f"predict.model={uri}",
                              f"predict.out={tmp_path / 'out'}"))
    tab = pq.read_table(tmp_path / "out" / "predictions.parquet")
    df = tab.to_pandas()
    assert len(df) == new.n and df["event"].tolist() == new.event.tolist() and df["mode"].tolist() == new.mode.tolist()
    P = np.stack(df["predicted"].to_numpy())
    np.testing.assert_allclose(P, model.predict(new.contexts), rtol=0, atol=1e-12)     # the logged model = the fitted one
    np.testing.assert_array_equal(np.stack(df["actual"].to_numpy()), new.profiles)
    np.testing.assert_allclose(np.stack(df["time_s"].to_numpy())[:, -1], new.durations_s)
    assert np.stack(df["tau"].to_numpy())[0].tolist() == np.linspace(0, 1, L).tolist()
    assert tab.schema.metadata[b"copacc.model_uri"].decode() == uri
    # scored: the manual and override events only; their metrics are the protocol's, recomputed here
    drv = np.isin(new.mode, ["manual", "override"])
    assert df["scored"].tolist() == drv.tolist() and df.loc[~drv, "mse"].isna().all()
    per = profile_metrics(new.profiles[drv], P[drv], new.durations_s[drv])
    ovr = new.mode[drv] == "override"
    for m in PROFILE_METRICS:
        assert out.metrics[f"predict/all/{m}"] == pytest.approx(np.nanmean(per[m]), rel=1e-12), m
        assert out.metrics[f"predict/override/{m}"] == pytest.approx(np.nanmean(per[m][ovr]), rel=1e-12), m
        np.testing.assert_allclose(df.loc[drv, m].to_numpy(), per[m], rtol=1e-12)
    summary = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert summary["n_events"] == drv.sum() == 16 and summary["subsets"]["manual"]["n_events"] == 8
    assert summary["subsets"]["all"]["mse"] == pytest.approx(out.metrics["predict/all/mse"], rel=1e-12)
    assert summary["in_sample"] is False and summary["source_run_id"] == uri.split("/")[1]
    assert summary["n_outside_training_range"] == sum(bool(s) for s in df["outside_training_range"])
    assert (tmp_path / "out" / "predicted_vs_actual.png").is_file()
    # the MLflow run of the prediction names its model and holds the metrics and the files
    tracking.setup("predict")
    run = mlflow.get_run(out.run_id)
    assert run.data.tags["source_model_uri"] == uri and run.data.tags["dataset_fingerprint"] == new.fingerprint
    assert run.data.metrics["predict/override/mse"] == pytest.approx(out.metrics["predict/override/mse"])
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(out.run_id)}
    assert {"metrics.json", "tables", "figures"} <= arts and summary["run_id"] == out.run_id


def test_predicting_the_training_data_says_so(tmp_path: Path, ridge) -> None:
    uri, model, train = ridge
    out = run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'train_es'}", f"predict.model={uri}",
                              f"predict.out={tmp_path / 'out'}", "predict.track=false"))
    assert out.summary["in_sample"] is True and out.run_id is None
    # the range is the training-mode events': those are inside it, the ACC's events need not be
    outside = pd.read_parquet(tmp_path / "out" / "predictions.parquet")["outside_training_range"]
    drv = np.isin(train.mode, ["manual", "override"])
    assert (outside[drv] == "").all() and (outside[~drv] != "").any()
    np.testing.assert_allclose(out.predictions, model.predict(train.contexts), rtol=0, atol=1e-12)


def test_a_drive_without_driver_modes_is_predicted_not_scored(tmp_path: Path, ridge) -> None:
    uri, model, _ = ridge
    acc = _eventset(6, seed=2, modes=["accepted_acc", "forced_acc"])
    acc.save(tmp_path / "acc_es")
    out = run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'acc_es'}", f"predict.model={uri}",
                              f"predict.out={tmp_path / 'out'}", "predict.track=false"))
    summary = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert summary["n_events"] == 0 and "no event of the modes ['manual', 'override'] (protocol.train_modes)" in summary["note"]
    assert summary["subsets"] == {"all": {"n_events": 0}, "manual": {"n_events": 0}, "override": {"n_events": 0}}
    assert set(out.metrics) == {"predict/all/n_events", "predict/manual/n_events", "predict/override/n_events"}
    df = pd.read_parquet(tmp_path / "out" / "predictions.parquet")
    assert len(df) == 6 and not df["scored"].any() and "mse" not in df
    np.testing.assert_allclose(np.stack(df["predicted"].to_numpy()), model.predict(acc.contexts), atol=1e-12)


@pytest.mark.parametrize("kind, message", [
    ("count", r"expects 11 context features \(ego_speed, rel_speed, .*mean_target_accel\); the EventSet .* has 10 "
              r"\(ego_speed, .*max_abs_lat_jerk\)"),
    ("names", r"expects 11 context features .*; the EventSet .* has .*: missing \['mean_target_accel'\], not known to "
              r"the model \['lead_accel'\]"),
    ("order", "the same names in another order"),
    ("points", r"predicts profiles of L = 20 points; the EventSet .* has L = 50 \(build it with build.profile_points=20"),
])
def test_an_eventset_the_model_cannot_read_is_an_error_naming_both(tmp_path: Path, ridge, kind: str, message: str) -> None:
    uri, _, _ = ridge
    names = {"count": FEATURE_NAMES[:10], "names": (*FEATURE_NAMES[:10], "lead_accel"),
             "order": (FEATURE_NAMES[1], FEATURE_NAMES[0], *FEATURE_NAMES[2:])}.get(kind, FEATURE_NAMES)
    _eventset(8, seed=3, names=names, profile_points=50 if kind == "points" else L).save(tmp_path / "bad_es")
    with pytest.raises(PredictError, match=message) as err:
        run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'bad_es'}", f"predict.model={uri}",
                            f"predict.out={tmp_path / 'out'}"))
    assert uri in str(err.value) and not (tmp_path / "out").exists()


@pytest.mark.parametrize("model, exc, message", [
    ("runs:/0123456789abcdef0123456789abcdef/model", PredictError,
     r"model 'runs:/0123456789abcdef0123456789abcdef/model' could not be loaded from the store .*mlruns: .*not found"),
    ("models:/m-0123456789abcdef", PredictError, r"could not be loaded from the store .*not found"),
    ("models:/copacc-nothing/3", PredictError, r"could not be loaded .*for a registered model, the URI of the logged model"),
    ("/no/such/model", FileNotFoundError, r"'predict.model': /no/such/model is neither a model URI .* nor an MLflow "
                                          r"model folder"),
    (None, PredictError, r"'predict.model' \(or model=… on the command line\): no model given"),
])
def test_a_model_that_cannot_be_loaded_is_an_error_naming_it(tmp_path: Path, store: Path, model, exc, message) -> None:
    _eventset(8, seed=3).save(tmp_path / "es")
    over = [] if model is None else [f"predict.model={model}"]
    with pytest.raises(exc, match=message):
        run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'es'}", *over))


def test_a_model_folder_loads_with_its_digest_only(tmp_path: Path, ridge) -> None:
    import mlflow

    from copacc import tracking
    uri, model, _ = ridge
    _eventset(8, seed=4).save(tmp_path / "es")
    tracking.setup("train")
    folder = Path(mlflow.artifacts.download_artifacts(artifact_uri=uri, dst_path=str(tmp_path / "model")))
    logged = mlflow.MlflowClient().search_logged_models(experiment_ids=[tracking.setup("train")])[0]
    digest = logged.tags[tracking.TAG_MODEL_SHA256]
    base = [f"eventset={tmp_path / 'es'}", f"predict.model={folder}", "predict.track=false", f"predict.out={tmp_path / 'o'}"]
    with pytest.raises(PredictError, match=r"give its digest predict.model_sha256=<the logged model's tag "
                                           r"copacc.artifact_sha256>, or predict.verify=false"):
        run_prediction(_cfg(tmp_path, *base))
    with pytest.raises(PredictError, match="its files differ from the hashes recorded"):
        run_prediction(_cfg(tmp_path, *base, f"predict.model_sha256={'0' * 64}"))
    out = run_prediction(_cfg(tmp_path, *base, f"predict.model_sha256={digest}"))
    np.testing.assert_allclose(out.predictions, model.predict(EventSet.load(tmp_path / "es").contexts), atol=1e-12)


def test_a_model_changed_in_the_store_is_refused(tmp_path: Path, ridge, store: Path) -> None:
    uri, _, _ = ridge
    _eventset(8, seed=4).save(tmp_path / "es")
    pkl = next(store.rglob("predictor.pkl"))
    pkl.write_bytes(pkl.read_bytes() + b"\0")
    with pytest.raises(PredictError, match=r"its files differ from the hashes recorded .*artifacts/predictor.pkl"):
        run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'es'}", f"predict.model={uri}"))


class _WindowMean:
    """A window-reading stand-in: the profile is the mean of the first window channel plus the first feature."""

    def predict(self, X: np.ndarray, windows: np.ndarray) -> np.ndarray:
        return np.tile(windows[:, 0].mean(axis=1, keepdims=True) + X[:, :1], (1, L))


def test_a_window_reading_model_gets_its_packed_input_and_refuses_other_windows(tmp_path: Path, store: Path) -> None:
    from copacc.zoo.base import PackedInputs, pack_inputs
    train = _eventset(12, seed=5, windows=(2, 7))
    train.save(tmp_path / "train_es")
    uri = _log_model(PackedInputs(_WindowMean(), 11, (2, 7)), pack_inputs(train.contexts, train.windows),
                     tmp_path / "train_es", train)
    new = _eventset(9, seed=6, windows=(2, 7))
    new.save(tmp_path / "new_es")
    out = run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'new_es'}", f"predict.model={uri}", "predict.track=false",
                              f"predict.out={tmp_path / 'o'}"))
    np.testing.assert_allclose(out.predictions, _WindowMean().predict(new.contexts, new.windows), atol=1e-12)
    for name, es, message in [("none", _eventset(9, seed=6), "and context windows of 2 channels x 7 samples; "
                                                             r"the EventSet .* has no context windows"),
                              ("short", _eventset(9, seed=6, windows=(2, 5)), "has windows of 2 channels x 5 samples")]:
        es.save(tmp_path / name)
        with pytest.raises(PredictError, match=message):
            run_prediction(_cfg(tmp_path, f"eventset={tmp_path / name}", f"predict.model={uri}", "predict.track=false"))


def test_a_registered_version_and_its_alias_predict_as_the_run(tmp_path: Path, ridge) -> None:
    from copacc import tracking
    uri, model, _ = ridge
    new = _eventset(8, seed=7)
    new.save(tmp_path / "es")
    tracking.setup("train")
    version = tracking.register_model(uri, "copacc-ridge-test")
    tracking.set_alias("copacc-ridge-test", "champion", version)
    for ref in (f"models:/copacc-ridge-test/{version}", "models:/copacc-ridge-test@champion"):
        out = run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'es'}", f"predict.model={ref}", "predict.track=false",
                                  f"predict.out={tmp_path / 'o'}"))
        np.testing.assert_allclose(out.predictions, model.predict(new.contexts), rtol=0, atol=1e-12)
        assert out.summary["model"] == ref and out.summary["source_run_id"] == uri.split("/")[1]


@pytest.mark.parametrize("over", ["predict.model=runs:/0123456789abcdef0123456789abcdef/model", "predict.model=/no/such",
                                  "predict.verify=maybe"])
def test_every_bad_input_is_one_the_apps_end_with_status_2(tmp_path: Path, store: Path, over: str,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    import logging

    from copacc.cli._errors import exit_on_bad_input
    _eventset(8, seed=3).save(tmp_path / "es")
    with pytest.raises(SystemExit) as done, exit_on_bad_input(logging.getLogger("copacc.predict")):
        run_prediction(_cfg(tmp_path, f"eventset={tmp_path / 'es'}", over))
    assert done.value.code == 2
    assert caplog.records[-1].levelname == "ERROR" and over.split("=", 1)[1] in caplog.records[-1].getMessage()


@pytest.mark.slow  # two app processes (~20 s each)
@pytest.mark.parametrize("case", ["no such run", "feature count"])
def test_the_app_ends_bad_input_with_status_2_and_the_message(tmp_path: Path, ridge, store: Path, case: str) -> None:
    uri, _, _ = ridge
    _eventset(8, seed=3, names=FEATURE_NAMES[:10]).save(tmp_path / "es")
    model = "runs:/0123456789abcdef0123456789abcdef/model" if case == "no such run" else uri
    env = {**os.environ, "COPACC_MLRUNS": str(store), "COLUMNS": "200"}
    r = subprocess.run([sys.executable, "-m", "copacc.cli.predict", f"model={model}", f"eventset={tmp_path / 'es'}",
                        f"hydra.run.dir={tmp_path / 'run'}"], cwd=ROOT, capture_output=True, text=True, env=env,
                       timeout=300)
    log = r.stdout + r.stderr
    assert r.returncode == 2, log[-3000:]
    assert "Traceback" not in log and f"model '{model}'" in log
    assert ("could not be loaded from the store" if case == "no such run" else "the EventSet") in log
    assert not (tmp_path / "run" / "predictions.parquet").exists()


# --------------------------------------------------------------------------------------------------
# the train app on one twin seed, predicting another seed and a real drive (slow: two twin simulations)
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def twin_model(tmp_path_factory: pytest.TempPathFactory, empty_db: Path):
    """A ridge trained by the train app (protocol paper) on twin seed 0, in a store of this module."""
    import shutil

    import mlflow

    from copacc.run.train import fit_and_log
    tmp = tmp_path_factory.mktemp("predict-twin")
    (tmp / "mlruns").mkdir()
    shutil.copy(empty_db, tmp / "mlruns" / "mlflow.db")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
        mp.delenv("MLFLOW_TRACKING_URI", raising=False)
        cfg = _cfg(tmp, *TWIN, "model=ridge", "protocol=paper", "experiment_name=train", "reuse=false", "seed=0",
                   "register=true")
        trained = fit_and_log(cfg, tmp / "train_run")
        yield tmp, trained
        mlflow.set_tracking_uri(None)


@pytest.fixture
def twin_store(twin_model, monkeypatch: pytest.MonkeyPatch):
    tmp, trained = twin_model
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
    return tmp, trained


@pytest.mark.slow  # simulates two small twin seeds and trains with the train app (~2 min)
def test_a_model_trained_on_one_twin_seed_predicts_another(twin_store, tmp_path: Path) -> None:
    from copacc.run.data import get_eventset
    tmp, trained = twin_store
    uri = f"runs:/{trained.run_id}/model"
    cfg = _cfg(tmp, *TWIN, "seed=1", f"predict.model={uri}", f"predict.out={tmp_path / 'out'}")
    out = run_prediction(cfg)
    es, ds, _ = get_eventset(cfg, quiet=True)
    assert ds is not None and es.fingerprint != trained.result.train.fingerprint
    df = pd.read_parquet(tmp_path / "out" / "predictions.parquet")
    assert len(df) == es.n == 44 and df["trip"].tolist() == es.trip.tolist() and df["event"].tolist() == es.event.tolist()
    P = np.stack(df["predicted"].to_numpy())
    np.testing.assert_allclose(P, trained.result.model.predict(es.contexts), rtol=0, atol=1e-12)
    drv = np.isin(es.mode, ["manual", "override"])
    per = profile_metrics(es.profiles[drv], P[drv], es.durations_s[drv])
    for m in PROFILE_METRICS:
        assert out.metrics[f"predict/all/{m}"] == pytest.approx(np.nanmean(per[m]), rel=1e-12), m
    assert out.summary["n_events"] == drv.sum() > 0 and out.summary["in_sample"] is False
    assert df["outside_training_range"].tolist() == _outside_of_training(trained.run_id, es)   # its EventSet was read
    # the prediction run names its drive (the twin's seed and data set: two seeds' EventSet folders share a name)
    # and logs it as its dataset input
    from mlflow.tracking import MlflowClient

    from copacc import tracking
    run = tracking.find_run(out.run_id)
    assert run.data.tags["drive"] == f"twin seed 1 ({ds.root.name})" and f"· twin seed 1 ({ds.root.name}) ·" in run.info.run_name
    inputs = MlflowClient(tracking.tracking_uri()).get_run(out.run_id).inputs.dataset_inputs
    assert [(d.dataset.name, d.dataset.digest) for d in inputs] == [(run.data.tags["drive"], es.fingerprint[:36])]
    assert [t.value for d in inputs for t in d.tags if t.key == "mlflow.data.context"] == ["prediction"]
    # the registered version under an alias (the models:/…@champion) loads the same model
    name, version = tracking.find_run(trained.run_id).data.tags["registered_model"].split("/")
    tracking.set_alias(name, "champion", version)
    again = run_prediction(_cfg(tmp, *TWIN, "seed=1", f"predict.model=models:/{name}@champion", "predict.track=false",
                                f"predict.out={tmp_path / 'again'}"))
    np.testing.assert_array_equal(again.predictions, out.predictions)


@pytest.fixture
def rav4_minute(tmp_path: Path) -> list[str]:
    """Overrides that build the comma2k19 RAV4 minute (candump + opendbc DBCs) with three demonstration
    annotations: two while the ACC follows a lead (accepted ACC), one while the driver accelerates on the
    gas pedal before the ACC is engaged (manual)."""
    data = require_path(shared_data_path() / "comma2k19-example" / "derived" / "seg40.candump.log", "comma2k19 candump log")
    dbc = [str(shared_data_path() / "opendbc-toyota" / n) for n in ("toyota_rav4_2017_pt_generated.dbc", "toyota_adas.dbc")]
    ann = tmp_path / "annotations.csv"
    ann.write_text("trip,event,t0,t_end\nseg40.candump,1,30.0,40.0\nseg40.candump,2,6.0,8.5\nseg40.candump,3,45.0,55.0\n")
    return [f"logs={data.parent}", f"annotations={ann}", "channels=toyota_rav4_comma2k19", "build.speed_limit_kmh=105",
            f"build.dbc_paths=[{','.join(dbc)}]", f"eventset_out={tmp_path / 'rav4_es'}"]


@pytest.mark.slow  # the twin model of the module fixture (~2 min) and the candump build
def test_the_comma2k19_minute_is_predicted_by_a_twin_model(twin_store, rav4_minute: list[str], tmp_path: Path) -> None:
    tmp, trained = twin_store
    uri = f"runs:/{trained.run_id}/model"
    out = run_prediction(_cfg(tmp, *rav4_minute, f"predict.model={uri}", f"predict.out={tmp_path / 'out'}"))
    es = EventSet.load(tmp_path / "rav4_es")            # the same features, L and window channels as the twin's
    assert es.feature_names == FEATURE_NAMES and es.L == trained.result.train.L
    df = pd.read_parquet(tmp_path / "out" / "predictions.parquet")
    assert df["mode"].tolist() == ["accepted_acc", "manual", "accepted_acc"] and df["scored"].tolist() == [False, True, False]
    np.testing.assert_allclose(np.stack(df["predicted"].to_numpy()), trained.result.model.predict(es.contexts), atol=1e-12)
    per = profile_metrics(es.profiles[[1]], out.predictions[[1]], es.durations_s[[1]])
    assert out.metrics["predict/all/n_events"] == 1 and out.metrics["predict/all/mse"] == pytest.approx(per["mse"][0])
    assert df["outside_training_range"].tolist() == _outside_of_training(trained.run_id, es)


def _outside_of_training(run_id: str, es: EventSet) -> list[str]:
    """Per event of ``es``, the features outside [min, max] of the driver-mode events the run trained on."""
    from copacc import tracking
    train = EventSet.load(tracking.find_run(run_id).data.tags["eventset"])
    drv = np.isin(train.mode, ["manual", "override"])
    lo, hi = train.contexts[drv].min(axis=0), train.contexts[drv].max(axis=0)
    return [",".join(f for f, o in zip(es.feature_names, (x < lo) | (x > hi)) if o) for x in es.contexts]
