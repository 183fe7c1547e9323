"""`python -m copacc.cli.search`: the search space, the trials' configs, the best experiment file,
kill and resume, pruning and the MLflow record (parent run per study, child run per trial)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf, open_dict

from copacc.search.best import best_experiment_yaml
from copacc.search.pruning import PruningReporter
from copacc.search.sampler import TrialSeededSampler
from copacc.search.space import (
    SearchConfigError,
    decode_params,
    format_override_value,
    param_overrides,
    parse_space,
    sample_params,
)
from tests.conftest import ROOT

#: the small twin of tests/cli/test_train_app.py (conf/debug/small.yaml), one job, no progress bars
SMALL = ["debug=small"]

TINY_RF = """\
# @package _global_
hparams_search:
  study_name: tiny_rf
  metric: hybrid/test/all/accuracy
  direction: maximize
  n_trials: 3
  storage: null
  best_out: null
  heartbeat_interval: 1
  grace_period: 2
  max_retry: 1
  poll_interval: 1
  sampler: {_target_: optuna.samplers.TPESampler, seed: '${seed}', n_startup_trials: 10}
  pruner: {_target_: optuna.pruners.NopPruner}
  params:
    model.classifier.n_estimators: {type: int, low: 5, high: 20}
    ++model.classifier.max_depth: {type: int, low: 2, high: 12}
    model.classifier.class_weight: {type: categorical, choices: [balanced, null]}
"""

PRUNE_CNN = """\
# @package _global_
hparams_search:
  study_name: prune_cnn
  metric: test/override/mse
  direction: minimize
  n_trials: 2
  storage: null
  best_out: null
  sampler: {_target_: optuna.samplers.TPESampler, seed: 0}
  pruner: {_target_: optuna.pruners.ThresholdPruner, upper: 0.0}   # every positive loss: pruned at once
  params:
    model.decoder.lr: {type: float, low: 1.0e-3, high: 1.0e-2, log: true}
    model.decoder.channels: {type: categorical, choices: [[8, 4], [16, 8]]}
"""


# --------------------------------------------------------------------------------------------
# the search space (pure functions)
# --------------------------------------------------------------------------------------------
SPACE = {
    "model.decoder.lr": {"type": "float", "low": 1e-4, "high": 1e-2, "log": True},
    "model.decoder.noise_std": {"type": "float", "low": 0.0, "high": 0.5, "step": 0.1},
    "model.decoder.hidden": {"type": "int", "low": 16, "high": 256, "log": True},
    "model.decoder.embedding_dim": {"type": "int", "low": 2, "high": 16, "step": 2},
    "model.decoder.loss": {"type": "categorical", "choices": ["mse", "huber"]},
    "model.decoder.channels": {"type": "categorical", "choices": [[16, 8], [32, 16, 8]]},
    "++model.classifier.max_depth": {"type": "categorical", "choices": [None, 4, 8]},
    "model/decoder": {"type": "categorical", "choices": ["cnn1d", "none"]},
}


def test_sample_params_each_type() -> None:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        trial = study.ask()
        v = sample_params(trial, SPACE)
        assert list(v) == list(SPACE)
        assert isinstance(v["model.decoder.lr"], float) and 1e-4 <= v["model.decoder.lr"] <= 1e-2
        assert min(abs(v["model.decoder.noise_std"] - 0.1 * i) for i in range(6)) < 1e-9
        assert isinstance(v["model.decoder.hidden"], int) and 16 <= v["model.decoder.hidden"] <= 256
        assert v["model.decoder.embedding_dim"] in range(2, 17, 2)
        assert v["model.decoder.loss"] in ("mse", "huber")
        assert v["model.decoder.channels"] in ([16, 8], [32, 16, 8])          # the list itself, not its label
        assert v["++model.classifier.max_depth"] in (None, 4, 8)
        assert v["model/decoder"] in ("cnn1d", "none")
        # Optuna stores primitives: a list choice is stored as its override text
        assert trial.params["model.decoder.channels"] in ("[16,8]", "[32,16,8]")
        assert "model.classifier.max_depth" in trial.params                   # names carry no '+'
        assert decode_params(trial.params, SPACE) == {k.lstrip("+"): x for k, x in v.items()}
        study.tell(trial, 0.0)


def test_param_overrides_parse_back_to_the_values() -> None:
    from hydra.core.override_parser.overrides_parser import OverridesParser
    values = {"a.f": 1e-05, "a.g": 0.30000000000000004, "a.i": -3, "a.s": "true", "a.q": "it's", "a.n": None,
              "a.b": False, "a.l": [32, 16], "a.d": {"x": 0.5, "y": "z"}, "model/decoder": "none", "++a.new": 7}
    parsed = OverridesParser.create().parse_overrides(param_overrides(values))
    assert [o.key_or_group for o in parsed] == [k.lstrip("+") for k in values]
    for o, v in zip(parsed, values.values()):
        assert o.value() == v and type(o.value()) is type(v)
    assert format_override_value(float("inf")) == "inf"
    with pytest.raises(ValueError, match="backslash"):
        format_override_value("a\\b")
    with pytest.raises(ValueError, match="cannot be written"):
        format_override_value(object())


@pytest.mark.parametrize("spec, match", [
    ({"type": "floot", "low": 0, "high": 1}, r"\['model.x'\]\.type = 'floot' is not one of float, int, categorical"),
    ({"low": 0, "high": 1}, r"\['model.x'\]\.type = None is not one of"),
    ({"type": "float", "low": 0}, r"\['model.x'\]: type float needs 'high'"),
    ({"type": "float", "low": 0, "hight": 1}, r"\['model.x'\]: unknown field\(s\) \['hight'\] for type float"),
    ({"type": "int", "low": 0.5, "high": 3}, r"\['model.x'\]\.low: expected an integer, got 0.5"),
    ({"type": "float", "low": "a", "high": 1}, r"\['model.x'\]\.low: expected a number"),
    ({"type": "float", "low": 1, "high": 0}, r"\['model.x'\]: .*low"),
    ({"type": "float", "low": 0.1, "high": 1, "log": True, "step": 0.1}, r"\['model.x'\]: "),
    ({"type": "float", "low": 0, "high": 1, "log": "yes"}, r"\['model.x'\]\.log: expected true or false"),
    ({"type": "categorical", "choices": []}, r"\['model.x'\]\.choices: expected a non-empty list"),
    ({"type": "categorical", "choices": [1, 1]}, r"\['model.x'\]\.choices: duplicate"),
    ("float", r"\['model.x'\]: expected a mapping"),
])
def test_bad_param_spec_names_the_key(spec, match) -> None:
    with pytest.raises(SearchConfigError, match=match):
        parse_space({"model.x": spec})


def test_bad_space() -> None:
    with pytest.raises(SearchConfigError, match=r"hparams_search\.params: expected a non-empty mapping"):
        parse_space({})
    with pytest.raises(SearchConfigError, match="more than once"):
        parse_space({"a.b": {"type": "int", "low": 0, "high": 1}, "++a.b": {"type": "int", "low": 0, "high": 1}})
    with pytest.raises(SearchConfigError, match="must be of type categorical"):
        parse_space({"model/decoder": {"type": "int", "low": 0, "high": 1}})


def test_search_space_files_parse_and_do_not_change_the_training_config() -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        plain = OmegaConf.to_container(compose(config_name="search"), resolve=True)
        assert plain.pop("hparams_search") is None            # the search's own root: no space chosen
        names = sorted(p.stem for p in (ROOT / "conf" / "hparams_search").glob("*.yaml"))
        assert {"cnn_decoder", "random_forest", "k_selection"} <= set(names)
        for name in names:
            cfg = OmegaConf.to_container(compose(config_name="search", overrides=[f"hparams_search={name}"]),
                                         resolve=True)
            hs = cfg.pop("hparams_search")
            assert cfg == plain, name                         # keys only under hparams_search
            assert hs["study_name"] == name and hs["direction"] in ("minimize", "maximize")
            for spec in parse_space(hs["params"]):
                if not spec.key.startswith("+"):
                    assert OmegaConf.select(OmegaConf.create(plain), spec.name) is not None, (name, spec.name)


# --------------------------------------------------------------------------------------------
# pruning callback, per-trial seeding, the experiment file
# --------------------------------------------------------------------------------------------
def test_pruning_reporter_reports_and_prunes() -> None:
    study = optuna.create_study(pruner=optuna.pruners.ThresholdPruner(upper=1.0))
    trial = study.ask()
    rep = PruningReporter(trial)
    rep(1, 0.5)
    rep(2, 0.7)                        # reported as the best so far, 0.5
    rep(1, 0.3)                        # a second fit: its epochs continue the steps
    assert rep.last_step == 3
    rep(2, 5.0)                        # best so far of this fit: 0.3, not pruned
    with pytest.raises(optuna.TrialPruned, match="step 5"):
        rep(1, 5.0)                    # a third fit starts over: 5.0 > 1.0
    study.tell(trial, state=optuna.trial.TrialState.PRUNED)
    assert study.trials[0].intermediate_values == {1: 0.5, 2: 0.5, 3: 0.3, 4: 0.3, 5: 5.0}

    # the copacc.zoo.monitor hook drives it, as the decoders' training loops do
    from copacc.zoo.monitor import monitoring, report
    study = optuna.create_study(pruner=optuna.pruners.MedianPruner(n_startup_trials=1, n_warmup_steps=0))
    study.add_trial(optuna.create_trial(value=0.1, intermediate_values={1: 0.1, 2: 0.1}))
    trial = study.ask()
    with pytest.raises(optuna.TrialPruned), monitoring(PruningReporter(trial)):
        for epoch in (1, 2):
            report(epoch, 1.0)
    assert trial.should_prune()


def test_trial_seeded_sampler_is_reproducible_per_trial_and_across_processes() -> None:
    def factory(seed: int) -> optuna.samplers.BaseSampler:
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=10)

    def objective(trial: optuna.Trial) -> float:
        return trial.suggest_float("x", 0, 1) + trial.suggest_int("k", 0, 100)

    storage = optuna.storages.InMemoryStorage()
    a = optuna.create_study(storage=storage, study_name="a", sampler=TrialSeededSampler(factory, 0))
    a.optimize(objective, n_trials=2)
    # "resume" with a fresh sampler (a new process): trial 2 does not repeat trial 0
    a2 = optuna.load_study(study_name="a", storage=storage, sampler=TrialSeededSampler(factory, 0))
    a2.optimize(objective, n_trials=2)
    b = optuna.create_study(sampler=TrialSeededSampler(factory, 0))
    b.optimize(objective, n_trials=4)
    pa, pb = [t.params for t in a2.trials], [t.params for t in b.trials]
    assert pa == pb                                       # same seed, same trial numbers: same draws
    assert len({tuple(p.items()) for p in pa}) == 4       # and no repeats after the "resume"


def test_best_experiment_yaml_composes_to_the_same_config(tmp_path: Path) -> None:
    over = ["experiment=paper", "model/decoder=none", "seed=3", "twin.trips.trip1.n_events=10",
            "twin.logger.formats=[parquet]", "model.classifier.n_estimators=17", "++model.classifier.max_depth=5",
            "model.classifier.class_weight=null", "model.k_selection.threshold=0.0123456789"]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        direct = compose(config_name="search", overrides=over, return_hydra_config=True)
        groups = set(direct.hydra.runtime.choices)
        text = best_experiment_yaml(over, groups, ["a header line"])
        f = tmp_path / "conf" / "experiment" / "best" / "t.yaml"
        f.parent.mkdir(parents=True)
        f.write_text(text)
        via_file = compose(config_name="search",
                           overrides=["experiment=best/t", f"hydra.searchpath=[file://{tmp_path / 'conf'}]"])
    assert text.startswith("# @package _global_\n# a header line\n")
    assert "- /experiment/paper" in text and "- override /model/decoder: none" in text
    with open_dict(direct):
        del direct["hydra"]
    assert OmegaConf.to_container(via_file, resolve=True) == OmegaConf.to_container(direct, resolve=True)


# --------------------------------------------------------------------------------------------
# the app
# --------------------------------------------------------------------------------------------
def _env(tmp: Path) -> dict[str, str]:
    return {**os.environ, "COPACC_MLRUNS": str(tmp / "mlruns"), "COLUMNS": "160", "PYTHONUNBUFFERED": "1"}


def _cmd(tmp: Path, space: str, *extra: str, cache: Path) -> list[str]:
    return [sys.executable, "-m", "copacc.cli.search", f"hparams_search={space}",
            f"hydra.searchpath=[file://{tmp / 'conf'}]", f"hydra.run.dir={tmp}/run", f"cache_dir={cache}",
            "experiment_name=search-test", *SMALL, *extra]


def test_a_collision_while_opening_the_storage_is_retried_and_another_error_is_not(tmp_path: Path, monkeypatch,
                                                                                 caplog) -> None:
    """Another program creating the same tables (PostgreSQL's DuplicateTable, a ProgrammingError) is retried;
    a ProgrammingError that is not a collision (permission denied) is raised at the first attempt."""
    import sqlalchemy.exc

    from copacc.search import storage
    real, calls = storage.make_storage, []

    def flaky(why: str):
        def make(*args, **kwargs):
            calls.append(why)
            if len(calls) == 1:
                raise sqlalchemy.exc.ProgrammingError("CREATE TABLE studies", {}, Exception(why))
            return real(*args, **kwargs)
        return make

    monkeypatch.setattr(storage.time, "sleep", lambda s: None)
    url = f"sqlite:///{tmp_path / 'optuna.db'}"
    opts = {"sampler": lambda: None, "pruner": lambda: None, "heartbeat_interval": 30, "grace_period": 120,
            "max_retry": 0}
    monkeypatch.setattr(storage, "make_storage", flaky('relation "studies" already exists'))
    study, _ = storage.create_study(url, "s", "minimize", **opts)
    assert study.study_name == "s" and len(calls) == 2
    assert "collided with another process (ProgrammingError: " in caplog.text
    calls.clear()
    monkeypatch.setattr(storage, "make_storage", flaky("permission denied for schema public"))
    with pytest.raises(sqlalchemy.exc.ProgrammingError, match="permission denied"):
        storage.create_study(f"sqlite:///{tmp_path / 'other.db'}", "s", "minimize", **opts)
    assert len(calls) == 1


def _space(tmp: Path, name: str, text: str) -> None:
    d = tmp / "conf" / "hparams_search"
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.yaml").write_text(text)


def _study(tmp: Path, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=f"sqlite:///{tmp / 'mlruns' / 'optuna.db'}")


def _mlflow(tmp: Path, monkeypatch):
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
    from mlflow.tracking import MlflowClient

    from copacc import tracking
    exp_id = tracking.setup("search-test")
    client = MlflowClient(tracking_uri=tracking.tracking_uri())
    runs = client.search_runs([exp_id], max_results=1000)
    parents = [r for r in runs if r.data.tags.get("search") == "optuna"]
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    return client, parents, children


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("search-cache")


def test_missing_search_space_is_a_clear_error(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "copacc.cli.search", f"hydra.run.dir={tmp_path}/run"], cwd=ROOT,
                       capture_output=True, text=True, env=_env(tmp_path), timeout=300)
    assert r.returncode == 2, r.stdout[-2000:] + r.stderr[-2000:]
    msg = r.stdout + r.stderr
    assert "choose a search space: hparams_search=<name>, one of [" in msg
    assert "cnn_decoder" in msg and "random_forest" in msg


@pytest.mark.slow
def test_search_writes_a_best_experiment_that_reproduces_the_best_trial(tmp_path: Path, cache: Path,
                                                                       monkeypatch) -> None:
    _space(tmp_path, "tiny_rf", TINY_RF)
    best_out = tmp_path / "conf" / "experiment" / "best" / "tiny_rf.yaml"
    r = subprocess.run(_cmd(tmp_path, "tiny_rf", "model/decoder=none", f"hparams_search.best_out={best_out}",
                            cache=cache), cwd=ROOT, capture_output=True, text=True, env=_env(tmp_path), timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    study = _study(tmp_path, "tiny_rf")
    states = [t.state for t in study.trials]
    assert states == [optuna.trial.TrialState.COMPLETE] * 3
    best = study.best_trial
    assert f"best trial {best.number}: hybrid/test/all/accuracy = " in r.stdout
    assert "experiment=best/tiny_rf" in r.stdout and best_out.is_file()
    text = best_out.read_text()
    assert text.startswith("# @package _global_\n")
    assert "- override /model/decoder: none" in text
    # the file composes (as the training app would) to the best trial's params...
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="search",
                      overrides=["experiment=best/tiny_rf", f"hydra.searchpath=[file://{tmp_path / 'conf'}]"])
    values = decode_params(best.params, yaml.safe_load(TINY_RF)["hparams_search"]["params"])
    assert len(values) == 3
    for key, v in values.items():
        assert OmegaConf.select(cfg, key) == v, key
    assert cfg.model.decoder._target_.endswith("CentroidDecoder") and cfg.twin.trips.trip1.n_events == 10
    # ... and to the exact config the best trial's MLflow run logged
    from copacc import tracking
    client, parents, children = _mlflow(tmp_path, monkeypatch)
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    parent = parents[0]
    assert study.user_attrs["mlflow_parent_runs"] == {tracking.tracking_uri(): parent.info.run_id}
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parent.info.run_id}
    assert sorted(c.data.tags["optuna_trial"] for c in children) == ["0", "1", "2"]
    assert {c.data.tags["optuna_state"] for c in children} == {"COMPLETE"}
    best_run = next(c for c in children if c.data.tags["optuna_trial"] == str(best.number))
    assert best_run.info.run_name == f"tiny_rf · trial {best.number}"
    # the run's params are its configuration's name and what the numbers depend on (model, protocol, build,
    # seed), as composed, each component by its class name
    plain = OmegaConf.to_container(cfg, resolve=True)
    want = tracking.readable_params(tracking.flatten({k: plain[k] for k in ("model", "protocol", "build", "seed")}))
    got = {k: v for k, v in best_run.data.params.items() if not k.startswith("data.")}
    assert got.pop("config") == best_run.data.tags["config_label"] and got == want
    assert best_run.data.metrics["hybrid/test/all/accuracy"] == best.value
    assert parent.data.metrics["best/hybrid/test/all/accuracy"] == best.value
    arts = {a.path for a in client.list_artifacts(parent.info.run_id, "best")}
    assert arts == {"best/tiny_rf.yaml"}


@pytest.mark.slow
def test_killed_search_resumes_in_the_same_study_and_parent_run(tmp_path: Path, cache: Path, monkeypatch) -> None:
    _space(tmp_path, "tiny_rf", TINY_RF)
    cmd = _cmd(tmp_path, "tiny_rf", "model/decoder=none", "hparams_search.n_trials=4",
               f"hparams_search.best_out={tmp_path}/best.yaml", cache=cache)
    log = open(tmp_path / "first.log", "w")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=_env(tmp_path))
    killed = None
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.3)
            if "MLflow parent run" not in (tmp_path / "first.log").read_text():
                continue        # the search has not created its study yet
            try:
                trials = _study(tmp_path, "tiny_rf").trials
            except Exception:  # noqa: BLE001 - the study or its tables do not exist yet
                continue
            states = [t.state for t in trials]
            if optuna.trial.TrialState.COMPLETE in states and optuna.trial.TrialState.RUNNING in states:
                running = trials[states.index(optuna.trial.TrialState.RUNNING)]
                if "choices" not in running.user_attrs:
                    continue    # not composed yet
                time.sleep(1.0)  # its MLflow run has started (the trial lasts a few seconds)
                killed = running.number
                proc.send_signal(signal.SIGKILL)
                break
    finally:
        if proc.poll() is None and killed is None:
            proc.kill()
        proc.wait(timeout=60)
        log.close()
    assert killed is not None, (tmp_path / "first.log").read_text()[-3000:]
    study = _study(tmp_path, "tiny_rf")
    assert study.trials[killed].state == optuna.trial.TrialState.RUNNING        # left behind by the kill
    parent_id = study.user_attrs["mlflow_parent_runs"]
    time.sleep(2.5)     # > grace_period: the killed trial's heartbeat is stale

    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=_env(tmp_path), timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    study = _study(tmp_path, "tiny_rf")
    S = optuna.trial.TrialState
    states = [t.state for t in study.trials]
    assert sum(s in (S.COMPLETE, S.PRUNED) for s in states) == 4, states
    assert states[killed] == S.FAIL and S.RUNNING not in states
    retried = [t for t in study.trials if t.system_attrs.get("failed_trial") == killed]
    assert len(retried) == 1 and retried[0].params == study.trials[killed].params      # re-run, same params
    assert study.user_attrs["mlflow_parent_runs"] == parent_id                           # the same parent
    _, parents, children = _mlflow(tmp_path, monkeypatch)
    assert len(parents) == 1 and parents[0].info.run_id in parent_id.values()
    assert parents[0].info.status == "FINISHED"
    by_trial = {c.data.tags["optuna_trial"]: c for c in children}
    assert len(children) == len(study.trials) == len(by_trial)
    # the killed trial's run is ended KILLED at resume (FAILED: a record, had it been killed before its run began)
    assert by_trial[str(killed)].info.status in ("KILLED", "FAILED")
    assert by_trial[str(killed)].data.tags["optuna_state"] == "FAIL"
    assert all(c.info.status == "FINISHED" for k, c in by_trial.items() if k != str(killed))


@pytest.mark.slow
def test_pruned_trials_are_recorded(tmp_path: Path, cache: Path, monkeypatch) -> None:
    _space(tmp_path, "prune_cnn", PRUNE_CNN)
    r = subprocess.run(_cmd(tmp_path, "prune_cnn", "model.decoder.max_epochs=5", "model.decoder.n_augment=1",
                            f"hparams_search.best_out={tmp_path}/best.yaml", cache=cache),
                       cwd=ROOT, capture_output=True, text=True, env=_env(tmp_path), timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    study = _study(tmp_path, "prune_cnn")
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.PRUNED] * 2
    for t in study.trials:      # pruned at the first epoch's report
        assert list(t.intermediate_values) == [1] and math.isfinite(t.intermediate_values[1])
    assert not (tmp_path / "best.yaml").exists()          # no complete trial, no best config
    _, parents, children = _mlflow(tmp_path, monkeypatch)
    assert len(parents) == 1 and len(children) == 2
    for c in children:
        assert c.data.tags["optuna_state"] == "PRUNED"
        assert c.info.status == "KILLED" and c.data.tags["error"].startswith("TrialPrunedKilled: pruned at step 1")


CRASH_RF = """\
# @package _global_
hparams_search:
  study_name: crash_rf
  best_out: null
  metric: hybrid/test/all/accuracy
  direction: maximize
  n_trials: 1
  max_failures_in_a_row: 2
  sampler: {_target_: optuna.samplers.RandomSampler, seed: 0}
  params:
    model.classifier.min_samples_leaf: {type: int, low: -5, high: -1}    # scikit-learn refuses these
"""


@pytest.mark.slow
def test_crashed_trials_are_recorded_and_do_not_stop_the_search(tmp_path: Path, cache: Path, monkeypatch) -> None:
    _space(tmp_path, "crash_rf", CRASH_RF)
    r = subprocess.run(_cmd(tmp_path, "crash_rf", "model/decoder=none", f"hparams_search.best_out={tmp_path}/b.yaml",
                            cache=cache), cwd=ROOT, capture_output=True, text=True, env=_env(tmp_path), timeout=600)
    # every trial crashes: the search goes on after the first crash and gives up after 2 in a row
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]
    assert "search crash_rf stopped: 2 trials in a row failed" in r.stdout + r.stderr
    study = _study(tmp_path, "crash_rf")
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.FAIL] * 2
    assert all("min_samples_leaf" in t.user_attrs["error"] for t in study.trials)
    _, parents, children = _mlflow(tmp_path, monkeypatch)
    assert len(parents) == 1 and parents[0].info.status == "FAILED"
    assert sorted(c.data.tags["optuna_trial"] for c in children) == ["0", "1"]
    for c in children:
        assert c.info.status == "FAILED" and c.data.tags["optuna_state"] == "FAIL"
        assert "min_samples_leaf" in c.data.tags["error"]
