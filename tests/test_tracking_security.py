"""Untrusted stores and secrets: a logged model whose files were changed is refused before anything is
unpickled; passwords in URLs never reach a param, tag, run name or the logged ``.hydra`` folder."""

from __future__ import annotations

import pickle
from pathlib import Path

import mlflow
import numpy as np
import pytest
from mlflow import MlflowClient

from copacc import tracking
from copacc.tracking.secrets import mask_credentials

SECRET = "pa55-w0rd"
URL = f"postgresql://optuna:{SECRET}@db.example:5432/study"


class _Mean:
    def __init__(self, y: np.ndarray) -> None:
        self.y = y

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.tile(self.y, (len(X), 1))


class _Payload:
    """Unpickling this writes a file: the stand-in for code run by a tampered pickle."""

    def __init__(self, flag: Path) -> None:
        self.flag = flag

    def __reduce__(self):
        return (Path.write_text, (self.flag, "payload ran"))


def _logged(store: Path) -> tuple[str, str]:
    with tracking.start_run("models") as run:
        uri = tracking.log_predictor(_Mean(np.arange(5.0)), name="model", input_example=np.zeros((2, 3)))
    return uri, run.info.run_id


def _predictor_file(store: Path) -> Path:
    found = [p for p in store.rglob("predictor.pkl")]
    assert len(found) == 1, found
    return found[0]


def test_an_untouched_model_loads_and_predicts(store: Path) -> None:
    uri, run_id = _logged(store)
    for u in (uri, f"runs:/{run_id}/model"):
        np.testing.assert_array_equal(tracking.load_predictor(u).predict(np.zeros((3, 3))), np.tile(np.arange(5.0), (3, 1)))
    model = MlflowClient(tracking.tracking_uri()).get_logged_model(uri.removeprefix("models:/"))
    assert len(model.tags[tracking.TAG_MODEL_SHA256]) == 64
    assert "artifacts/predictor.pkl" in model.tags[tracking.TAG_MODEL_MANIFEST]


def test_a_swapped_pickle_is_refused_before_it_runs(store: Path, tmp_path: Path) -> None:
    uri, run_id = _logged(store)
    flag = tmp_path / "pwned.txt"
    _predictor_file(store).write_bytes(pickle.dumps(_Payload(flag)))
    for u in (uri, f"runs:/{run_id}/model"):
        with pytest.raises(tracking.ModelIntegrityError, match=r"artifacts/predictor\.pkl"):
            tracking.load_predictor(u)
    assert not flag.exists(), "the payload ran although the model was refused"
    # what the check guards against: without it, loading runs the payload
    with pytest.raises(Exception):          # noqa: B017 - the payload is no predictor: whatever fails after it ran
        mlflow.pyfunc.load_model(uri).predict(np.zeros((1, 3)))
    assert flag.read_text() == "payload ran"


def test_a_changed_model_script_is_refused(store: Path) -> None:
    uri, _ = _logged(store)
    script = [p for p in store.rglob("copacc_model.py")]
    assert script
    script[0].write_text(script[0].read_text() + "\nimport os  # injected\n")
    with pytest.raises(tracking.ModelIntegrityError, match="copacc_model.py"):
        tracking.load_predictor(uri)


def test_a_folder_without_a_record_needs_a_digest_or_an_explicit_opt_out(store: Path, tmp_path: Path) -> None:
    uri, _ = _logged(store)
    local = Path(mlflow.artifacts.download_artifacts(artifact_uri=uri, dst_path=str(tmp_path / "copy")))
    with pytest.raises(tracking.ModelIntegrityError, match="no file hashes are recorded"):
        tracking.load_predictor(str(local))
    model = MlflowClient(tracking.tracking_uri()).get_logged_model(uri.removeprefix("models:/"))
    digest = model.tags[tracking.TAG_MODEL_SHA256]
    assert tracking.load_predictor(str(local), expected_sha256=digest).predict(np.zeros((1, 3))).shape == (1, 5)
    with pytest.raises(tracking.ModelIntegrityError):
        tracking.load_predictor(str(local), expected_sha256="0" * 64)
    assert tracking.load_predictor(str(local), verify=False).predict(np.zeros((1, 3))).shape == (1, 5)


@pytest.mark.parametrize("text, masked", [
    (URL, "postgresql://optuna:***@db.example:5432/study"),
    ("hparams_search.storage=mysql://a:b@h/x", "hparams_search.storage=mysql://a:***@h/x"),
    ("https://h/x?token=abc&n=1", "https://h/x?token=***&n=1"),
    ("sqlite:////tmp/a:b/optuna.db", "sqlite:////tmp/a:b/optuna.db"),
    ("postgresql://user@db/optuna", "postgresql://user@db/optuna"),
    ("model.alpha=1.0", "model.alpha=1.0"),
])
def test_mask_credentials(text: str, masked: str) -> None:
    assert mask_credentials(text) == masked
    assert mask_credentials(masked) == masked


def test_no_password_reaches_params_tags_names_or_the_hydra_folder(store: Path, tmp_path: Path) -> None:
    hydra = tmp_path / ".hydra"
    hydra.mkdir()
    (hydra / "overrides.yaml").write_text(f"- hparams_search.storage={URL}\n")
    (hydra / "config.yaml").write_text(f"hparams_search:\n  storage: {URL}\n")
    with tracking.start_run("secrets", run_name=f"search {URL}", tags={"optuna_storage": URL}) as run:
        tracking.log_params({"hparams_search": {"storage": URL}, "other": [URL]})
        tracking.set_tags({"sweep_overrides": f"seed=1 hparams_search.storage={URL}"})
        tracking.log_dir(hydra, ".hydra")
    pid = tracking.create_run("secrets", run_name=URL, tags={"u": URL})
    tracking.end_run(pid, tags={"v": URL})
    client = MlflowClient(tracking.tracking_uri())
    for rid in (run.info.run_id, pid):
        r = client.get_run(rid)
        seen = [*r.data.params.values(), *r.data.tags.values(), r.info.run_name]
        assert not [v for v in seen if SECRET in v]
    r = client.get_run(run.info.run_id)
    assert r.data.params["hparams_search.storage"] == "postgresql://optuna:***@db.example:5432/study"
    dl = Path(client.download_artifacts(run.info.run_id, ".hydra", str(tmp_path / "dl")))
    texts = [p.read_text() for p in dl.iterdir()]
    assert len(texts) == 2 and all(SECRET not in t and "optuna:***@" in t for t in texts)
    assert SECRET in (hydra / "config.yaml").read_text()      # the user's own folder is left as it was
