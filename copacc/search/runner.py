"""The trial loop of a search worker: run trials until the study has ``n_trials`` finished ones.

:func:`run_search` opens (or resumes) the study and its MLflow parent run, then loops. A trial
samples the space, composes the full training config (base overrides + trial overrides), calls
:func:`copacc.run.train.fit_and_log` with a :class:`~copacc.search.pruning.PruningReporter`
installed, and its value is ``metrics[hparams_search.metric]``.

Stop conditions
---------------
``n_trials`` is the number of *finished* (COMPLETE + PRUNED) trials wanted in the whole study:
rerunning the same command after an interruption runs only the missing ones, and several
processes started with the same storage and study name share the work. A worker starts a new
trial only while ``finished + running < n_trials``; otherwise it waits for the running trials to
end (or go stale, :mod:`copacc.search.storage`) and stops when ``n_trials`` are finished, so at
most ``workers - 1`` extra trials run when workers race. A crashed trial is FAIL in the study
(user attribute ``error``) and the search goes on, until ``max_failures_in_a_row`` trials failed in
a row (:class:`SearchStopped`). Ctrl-C or SIGTERM fails the current trial cleanly (its child run
KILLED) and stops the worker.
"""

from __future__ import annotations

import contextlib
import logging
import math
import signal
import time
import warnings
from collections.abc import Iterator
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf
from optuna.trial import FrozenTrial, TrialState

from copacc.search.best import write_best
from copacc.search.config import SearchSettings
from copacc.search.pruning import PruningReporter, make_pruner
from copacc.search.records import StudyRecord
from copacc.search.sampler import make_sampler
from copacc.search.space import NODE, decode_params, param_overrides, sample_params
from copacc.search.storage import (
    FINISHED,
    StaleTrialCallback,
    check_study,
    create_study,
    fail_running_trials,
    safe_url,
    trial_counts,
)

__all__ = ["SearchStopped", "SearchWorker", "run_search"]

_log = logging.getLogger("copacc.search")


class SearchStopped(RuntimeError):
    """The search stopped before ``n_trials`` were finished (too many failed trials in a row)."""


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt, so that a terminated worker fails its trial cleanly."""
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")
    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _quiet_optuna() -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    optuna.logging.disable_default_handler()
    optuna.logging.enable_propagation()      # through Hydra's logging (console and the job's log file)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


class SearchWorker:
    """One worker of a study: the state shared by the objective and the trial callback.

    Parameters
    ----------
    cfg : DictConfig
        The config of the running Hydra app (:meth:`SearchSettings.from_app`).
    """

    def __init__(self, cfg: DictConfig) -> None:
        self.s = SearchSettings.from_app(cfg)
        self.record = StudyRecord(self.s)
        self._t0: dict[int, float] = {}
        self._last_state: TrialState | None = None
        self._stale: StaleTrialCallback | None = None
        self.study: optuna.Study | None = None

    def open_study(self) -> optuna.Study:
        """Create or load the study; check it matches this search (direction, metric, experiment)."""
        s = self.s
        study, self._stale = create_study(
            s.storage_url, s.study_name, s.direction, sampler=lambda: make_sampler(s.hs["sampler"]),
            pruner=lambda: make_pruner(s.hs["pruner"]), heartbeat_interval=s.hs["heartbeat_interval"],
            grace_period=s.hs["grace_period"], max_retry=s.hs["max_retry"])
        self._stale.on_stale = self.record.record_stale
        check_study(study, url=s.storage_url, direction=s.direction, metric=s.metric, experiment=s.experiment,
                    base_overrides=s.base_overrides, space_name=s.space_name)
        self.study = study
        return study

    def fail_running_trials(self) -> None:
        """``exclusive``: fail (and re-queue) every RUNNING trial, for a study no other worker uses."""
        assert self.study is not None and self._stale is not None
        fail_running_trials(self.study, self._stale, self.record.record_stale)

    def objective(self, trial: optuna.Trial) -> float:
        """Run one trial: sample, compose, fit and log; return the metric."""
        from copacc.run.train import fit_and_log
        from copacc.zoo.monitor import monitoring

        s, n = self.s, trial.number
        self._t0[n] = time.perf_counter()
        trial_dir = s.run_dir / "trials" / f"{n:04d}"
        try:
            values = sample_params(trial, s.specs)
            overrides = [*s.base_overrides, *param_overrides(values)]
            trial.set_user_attr("overrides", overrides)
            tcfg, choices = s.compose(overrides)
            trial.set_user_attr("choices", choices)
            (trial_dir / ".hydra").mkdir(parents=True, exist_ok=True)
            OmegaConf.save(tcfg, trial_dir / ".hydra" / "config.yaml")
            OmegaConf.save(OmegaConf.create(list(overrides)), trial_dir / ".hydra" / "overrides.yaml")
            tags = self.record.child_tags(n, choices)
            _log.info("trial %d: %s", n, " ".join(param_overrides(values)))
            with open(trial_dir / "report.txt", "w") as out, contextlib.redirect_stdout(out), \
                    monitoring(PruningReporter(trial)):
                metrics = fit_and_log(tcfg, trial_dir, parent_run_id=self.record.parent_run_id,
                                      run_name=f"{s.study_name} · trial {n}", extra_tags=tags,
                                      label=f"{s.study_name} trial {n}", reuse=False).metrics
            if s.metric not in metrics:
                raise KeyError(f"{NODE}.metric {s.metric!r} is not among the run's metrics: "
                               f"{', '.join(sorted(metrics))}")
            value = float(metrics[s.metric])
            if not math.isfinite(value):
                raise ValueError(f"{s.metric} = {value} is not finite")
            return value
        except optuna.TrialPruned:
            raise
        except Exception as err:
            trial.set_user_attr("error", f"{type(err).__name__}: {err}"[:2000])
            raise
        finally:
            self.record.link_child(trial)

    def after_trial(self, study: optuna.Study, ft: FrozenTrial) -> None:
        """Optuna callback: tag the child run with the trial's state, log progress to the parent."""
        self._last_state = ft.state
        try:
            c, best_txt = self.record.record_trial(study, ft)
        except Exception:  # noqa: BLE001 - a tracking hiccup must not stop the search
            _log.exception("trial %d: could not record it in MLflow", ft.number)
            c, best_txt = trial_counts(study), "?"
        dt = time.perf_counter() - self._t0.get(ft.number, time.perf_counter())
        what = {TrialState.COMPLETE: f"{self.s.metric} = {ft.value:.4g}" if ft.value is not None else "",
                TrialState.PRUNED: f"pruned at step {ft.last_step}",
                TrialState.FAIL: ft.user_attrs.get("error", "failed")}.get(ft.state, "")
        _log.info("trial %d %s: %s in %.1f s — %d/%d finished, %s", ft.number, ft.state.name, what, dt,
                  c["finished"], self.s.n_trials, best_txt)

    def loop(self) -> str:
        """Run trials until ``n_trials`` are finished in the study; return why it stopped."""
        assert self.study is not None
        hs, n_trials = self.s.hs, self.s.n_trials
        failures, waited_log = 0, 0.0
        while True:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                optuna.storages.fail_stale_trials(self.study)
            c = trial_counts(self.study)
            if c["finished"] >= n_trials:
                return "done"
            if c["finished"] + c["RUNNING"] >= n_trials:
                if time.monotonic() - waited_log > 60:
                    running = [t.number for t in self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))]
                    _log.info("%d/%d finished; waiting for the running trial(s) %s of other workers (a dead "
                              "worker's trial is failed after %d s without heartbeat)", c["finished"],
                              n_trials, running, hs["grace_period"])
                    waited_log = time.monotonic()
                time.sleep(float(hs["poll_interval"]))
                continue
            self._last_state = None
            self.study.optimize(self.objective, n_trials=1, catch=(Exception,), callbacks=[self.after_trial])
            failures = 0 if self._last_state in FINISHED else failures + 1
            if failures >= hs["max_failures_in_a_row"]:
                return f"{failures} trials in a row failed"

    def finish(self, reason: str) -> float:
        """Log the summary to the parent run, write the best experiment file, end the parent."""
        assert self.study is not None
        s, c = self.s, trial_counts(self.study)
        tags: dict[str, Any] = {"n_complete": c["COMPLETE"], "n_pruned": c["PRUNED"], "n_failed": c["FAIL"],
                                "stop_reason": reason}
        self.record.log_trials_table(self.study)
        try:
            best = self.study.best_trial
        except ValueError:
            _log.warning("study %s has no complete trial: no best experiment file", s.study_name)
            self.record.end_parent("FAILED" if reason != "done" else "FINISHED", tags)
            return math.nan
        path, cmd = write_best(s, best)
        self.record.log_best_file(path)
        params = decode_params(best.params, s.specs)
        tags.update({"best_trial": best.number, "best_value": best.value, "best_experiment": str(path),
                     "best_params": params})
        self.record.end_parent("FINISHED" if reason == "done" else "FAILED", tags)
        print(f"study {s.study_name}: {c['COMPLETE']} complete, {c['PRUNED']} pruned, {c['FAIL']} failed trials")
        print(f"best trial {best.number}: {s.metric} = {best.value:.6g} ({s.direction})")
        for k, v in params.items():
            print(f"  {k} = {v!r}")
        print(f"best config: {path}\nreproduce it with:\n  {cmd}")
        return float(best.value)


def run_search(cfg: DictConfig) -> float:
    """Run (or resume) the search of ``cfg.hparams_search``; return the best value (NaN if none).

    Must run inside a Hydra app (it composes the trials' configs with ``hydra.compose``).

    Raises
    ------
    SearchConfigError
        For a missing or bad search space.
    SearchStopped
        When ``max_failures_in_a_row`` trials failed in a row (the summary is logged first).
    """
    _quiet_optuna()
    w = SearchWorker(cfg)
    s, study = w.s, w.open_study()
    w.record.open_parent(study)
    if s.hs["exclusive"]:
        w.fail_running_trials()
    c = trial_counts(study)
    _log.info("study %s (%s): %d/%d finished, %d running, %d failed; metric %s (%s)", s.study_name,
              safe_url(s.storage_url), c["finished"], s.n_trials, c["RUNNING"], c["FAIL"], s.metric, s.direction)
    with _sigterm_as_interrupt():
        try:
            reason = w.loop()
        except KeyboardInterrupt:
            w.record.record_interrupt(study)
            _log.warning("search interrupted; rerun the same command to resume study %s", s.study_name)
            raise
    value = w.finish(reason)
    if reason != "done":
        raise SearchStopped(f"search {s.study_name} stopped: {reason} (see the log and the trials' MLflow runs)")
    return value
