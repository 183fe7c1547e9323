"""The MLflow record of a search: one parent run per study, one child run per trial.

The study has one parent run (``search <study>``) in the experiment ``experiment_name``; every
trial is a child run (``<study> · trial <n>``, tags ``optuna_study``, ``optuna_trial`` and, once it
ended, ``optuna_state`` = COMPLETE | PRUNED | FAIL). A pruned trial's child ends KILLED (not a
failure: the pruner stopped it) with the error ``TrialPrunedKilled: pruned at step …``; a crashed trial's child ends FAILED with its error; a trial that crashed
before its run started gets a FAILED child all the same; a dead worker's trial's child ends
KILLED. The parent logs ``best/<metric>`` and ``trial/<metric>`` per trial number, the trials
table (``tables/optuna_trials.csv``) and the best experiment file (``best/<study>.yaml``). Its id
is kept in the study's user attributes (``mlflow_parent_runs``: tracking URI -> run id), so a
resumed search reopens the same parent, and workers that start at once — on one machine or many —
share one: it is found or created under a lock of the study's storage (:meth:`StudyRecord.open_parent`).

MLflow is reached only through :mod:`copacc.tracking` (imported on first use: MLflow is slow to import).
"""

from __future__ import annotations

import contextlib
import logging
import tempfile
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from copacc.search.config import SearchSettings
from copacc.search.space import NODE
from copacc.search.storage import safe_url, trial_counts
from copacc.tracking.dblock import database_lock

__all__ = ["CHOICE_GROUPS", "PARENT_LOCK", "StudyRecord"]

_log = logging.getLogger("copacc.search")

#: the config groups whose choices are tagged on each trial's run (``choice.<group>``).
CHOICE_GROUPS = ("model", "experiment", "protocol")
#: the storage lock under which a worker finds or creates the study's parent run (:meth:`StudyRecord.open_parent`)
PARENT_LOCK = "copacc.search.parent:{study}"


class StudyRecord:
    """The MLflow runs of one worker's search: the study's parent run and the trials' child runs.

    Parameters
    ----------
    s : SearchSettings
        The search.

    Attributes
    ----------
    parent_run_id : str or None
        The parent run, once :meth:`open_parent` ran.
    children : dict of int to str
        Trial number -> child run id, for the trials this worker ran.
    """

    def __init__(self, s: SearchSettings) -> None:
        self.s = s
        self.parent_run_id: str | None = None
        self.children: dict[int, str] = {}

    # -- the parent run ----------------------------------------------------------------------
    def open_parent(self, study: optuna.Study) -> str:
        """Create the study's MLflow parent run, or reopen the one recorded in the study.

        One parent run per study and tracking URI, however many workers start at once on however many
        machines. A worker reopens the run recorded in the study's ``mlflow_parent_runs`` for its
        tracking URI; if there is none (or it cannot be reopened), it takes the storage's lock
        :data:`PARENT_LOCK` (:func:`~copacc.tracking.dblock.database_lock`: a PostgreSQL advisory lock that
        workers on every machine share; a file lock beside an SQLite study), looks again, and only if
        the run is still missing creates it and records it in the study before releasing the lock. The
        first worker creates the parent; every other one finds it recorded.
        """
        from copacc import tracking
        s = self.s
        tracking.setup(s.experiment)
        run_id = self._reopen_recorded(tracking, study, quiet=True)
        if run_id is None:
            with self.parent_lock():
                run_id = self._reopen_recorded(tracking, study, quiet=False)
                if run_id is None:
                    run_id = self._create_parent(tracking)
                    runs = dict(study.user_attrs.get("mlflow_parent_runs") or {})
                    runs[s.tracking_uri] = run_id
                    study.set_user_attr("mlflow_parent_runs", runs)   # committed before the lock is released
                    _log.info("MLflow parent run %s (experiment %s)", run_id, s.experiment)
        tracking.set_tags({"n_trials": s.n_trials}, run_id=run_id)
        self.parent_run_id = run_id
        return run_id

    def _reopen_recorded(self, tracking: ModuleType, study: optuna.Study, quiet: bool) -> str | None:
        """The parent run the study records for this tracking URI, reopened through ``tracking``
        (:mod:`copacc.tracking`); None if there is none or it cannot be reopened (deleted: a warning
        unless ``quiet``)."""
        run_id = (study.user_attrs.get("mlflow_parent_runs") or {}).get(self.s.tracking_uri)
        if run_id is None:
            return None
        try:
            tracking.reopen_run(run_id)
        except Exception as err:  # noqa: BLE001 - deleted or unreadable: a new parent is created
            if not quiet:
                _log.warning("the study's MLflow parent run %s cannot be reopened (%s); creating a new one",
                             run_id, err)
            return None
        _log.info("reusing the study's MLflow parent run %s", run_id)
        return run_id

    def _create_parent(self, tracking: ModuleType) -> str:
        """A new parent run (through ``tracking``, :mod:`copacc.tracking`) with the search's tags, params
        and the search command's Hydra config."""
        s = self.s
        # n_trials is set again by every worker that reopens the parent: created here, so that those are
        # updates of an existing tag (two workers inserting a tag at once collide, see parent_lock)
        run_id = tracking.create_run(s.experiment, run_name=f"search {s.study_name}", tags={
            "search": "optuna", "optuna_study": s.study_name, "hparams_search": s.space_name,
            "optuna_storage": safe_url(s.storage_url), "metric": s.metric, "n_trials": s.n_trials,
            "direction": s.direction, "base_overrides": " ".join(s.base_overrides)})
        tracking.log_params({NODE: {k: v for k, v in s.hs.items() if k != "params"},
                             "params": {p.name: {k: v for k, v in s.hs["params"][p.key].items()}
                                        for p in s.specs}}, run_id=run_id)
        hydra_dir = s.run_dir / ".hydra"
        if hydra_dir.is_dir():
            tracking.log_dir(hydra_dir, ".hydra", run_id=run_id)   # the search command's config
        return run_id

    def parent_lock(self) -> contextlib.AbstractContextManager:
        """The study's lock :data:`PARENT_LOCK`, held while this worker writes to the shared parent run.

        Every worker of a study logs its trials' progress to the shared parent run and ends it with its
        own summary, often at the same instant (the last trials end together). MLflow's SQL store sets a
        tag by reading, then inserting it, so two workers setting a tag the parent does not have yet
        collide (``UniqueViolation`` on ``tag_pk``, through a tracking server too), and two uploads of one
        artifact path interleave: the workers take turns.
        """
        return database_lock(self.s.storage_url, PARENT_LOCK.format(study=self.s.study_name))

    def log_trials_table(self, study: optuna.Study) -> None:
        """Log the study's trials table to the parent (``tables/optuna_trials.csv``); errors are logged."""
        from copacc import tracking
        try:
            with self.parent_lock():
                tracking.log_table(study.trials_dataframe(), "optuna_trials", run_id=self.parent_run_id)
        except Exception:  # noqa: BLE001
            _log.exception("could not log the trials table")

    def log_best_file(self, path: Path) -> None:
        """Log the best experiment file to the parent, as ``best/<file name>``."""
        from copacc import tracking
        with tempfile.TemporaryDirectory() as tmp, self.parent_lock():
            (Path(tmp) / path.name).write_text(path.read_text())
            tracking.log_dir(Path(tmp), "best", run_id=self.parent_run_id)

    def end_parent(self, status: str, tags: Mapping[str, Any]) -> None:
        """End the parent run with ``status`` and the summary ``tags`` (under :meth:`parent_lock`)."""
        from copacc import tracking
        with self.parent_lock():
            tracking.end_run(self.parent_run_id, status, tags=tags)

    def record_interrupt(self, study: optuna.Study) -> None:
        """After Ctrl-C or SIGTERM: tag the failed trials' runs, end the parent KILLED (errors ignored)."""
        from copacc import tracking
        for n, rid in self.children.items():
            with contextlib.suppress(Exception):
                if study.trials[n].state == TrialState.FAIL:
                    tracking.set_tags({"optuna_state": "FAIL"}, run_id=rid)
        with contextlib.suppress(Exception):
            tracking.end_run(self.parent_run_id, "KILLED", tags={"stop_reason": "interrupted"})

    # -- the child runs ----------------------------------------------------------------------
    def child_tags(self, number: int, choices: Mapping[str, str | None]) -> dict[str, str]:
        """The tags of trial ``number``'s run (study, trial, the choices of :data:`CHOICE_GROUPS`)."""
        return {"optuna_study": self.s.study_name, "optuna_trial": str(number),
                **{f"choice.{k}": v for k, v in choices.items()
                   if k.split("/")[0] in CHOICE_GROUPS and v is not None}}

    def find_child(self, number: int) -> str | None:
        """The latest child run of trial ``number`` (None if it has none)."""
        from copacc import tracking
        runs = [r for r in tracking.child_runs(self.s.experiment, self.parent_run_id)
                if r.data.tags.get("optuna_trial") == str(number)
                and r.data.tags.get("optuna_study") == self.s.study_name]
        return max(runs, key=lambda r: r.info.start_time or 0).info.run_id if runs else None

    def link_child(self, trial: optuna.Trial) -> None:
        """Remember the run of a trial that just ended (user attribute ``mlflow_run_id``); errors are logged."""
        try:
            run_id = self.find_child(trial.number)
            if run_id is not None:
                self.children[trial.number] = run_id
                trial.set_user_attr("mlflow_run_id", run_id)
        except Exception:  # noqa: BLE001 - bookkeeping must not hide the trial's own outcome
            _log.exception("trial %d: could not find its MLflow run", trial.number)

    def record_missing_child(self, ft: FrozenTrial) -> str:
        """A FAILED child run for a trial that crashed before its run started."""
        from copacc import tracking
        run_id = tracking.create_run(self.s.experiment, run_name=f"{self.s.study_name} · trial {ft.number}", tags={
            "mlflow.parentRunId": self.parent_run_id, "optuna_study": self.s.study_name,
            "optuna_trial": str(ft.number), "optuna_state": TrialState.FAIL.name,
            "error": ft.user_attrs.get("error", "the trial ended before its run started"),
            "overrides": " ".join(ft.user_attrs.get("overrides", []))})
        tracking.end_run(run_id, "FAILED")
        return run_id

    def record_stale(self, ft: FrozenTrial,
                     why: str = "the worker died during the trial (no heartbeat); re-queued") -> None:
        """End the MLflow child run of a trial whose worker died (KILLED, ``optuna_state`` FAIL)."""
        from copacc import tracking
        if self.parent_run_id is None:
            return
        run_id = self.find_child(ft.number)
        if run_id is None:
            self.record_missing_child(ft)
            return
        tracking.end_run(run_id, "KILLED", tags={"optuna_state": "FAIL", "error": why})

    def record_trial(self, study: optuna.Study, ft: FrozenTrial) -> tuple[dict[str, int], str]:
        """Tag the ended trial's child run with its state and log the progress to the parent.

        Returns
        -------
        (dict, str)
            The study's :func:`~copacc.search.storage.trial_counts` and a note on the best trial.
        """
        from copacc import tracking
        metric = self.s.metric
        run_id = self.children.get(ft.number)
        if run_id is not None:
            tracking.set_tags({"optuna_state": ft.state.name}, run_id=run_id)
        else:
            self.record_missing_child(ft)
        c = trial_counts(study)
        m: dict[str, float] = {"search/n_finished": c["finished"], "search/n_failed": c["FAIL"]}
        if ft.state == TrialState.COMPLETE:
            m[f"trial/{metric}"] = float(ft.value)
        try:
            best = study.best_trial
            m[f"best/{metric}"] = float(best.value)
            best_txt = f"best {best.value:.4g} (trial {best.number})"
        except ValueError:
            best_txt = "no complete trial yet"
        with self.parent_lock():          # the shared parent: one writer at a time
            tracking.log_metrics(m, step=ft.number, run_id=self.parent_run_id)
        return c, best_txt
