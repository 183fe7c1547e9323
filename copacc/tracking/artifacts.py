"""Run artifacts: folders, figures (PNG with an SVG/PDF beside it), tables, text and HTML; reading them back."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from copacc.tracking.runs import _client, _run_id

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["log_dir", "log_figure", "log_table", "log_text", "log_file", "download_artifact", "list_artifacts"]

_VECTOR_SUFFIXES = (".svg", ".pdf")


def log_dir(path: Path, artifact_path: str, run_id: str | None = None) -> None:
    """Log the contents of a folder (e.g. the run's ``.hydra`` folder) under ``artifact_path``.

    Passwords in URLs inside its text files are masked first (:mod:`copacc.tracking.secrets`); the
    folder on disk is left as it is.
    """
    from copacc.tracking.secrets import masked_copy
    path = Path(path)
    if not path.is_dir():
        raise NotADirectoryError(path)
    with tempfile.TemporaryDirectory() as tmp:
        _client().log_artifacts(_run_id(run_id), str(masked_copy(path, Path(tmp) / path.name)), artifact_path)


def log_figure(path: Path, artifact_path: str = "figures", run_id: str | None = None) -> None:
    """Log an image file (a PNG written by :mod:`copacc.plots`) under ``artifact_path``, with its
    vector versions (the same name with ``.svg`` / ``.pdf``) when they exist beside it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(path)
    rid = _run_id(run_id)
    for p in [path, *(path.with_suffix(s) for s in _VECTOR_SUFFIXES)]:
        if p.is_file():
            _client().log_artifact(rid, str(p), artifact_path)


def log_table(df: pd.DataFrame, name: str, run_id: str | None = None, fmt: str = "csv",
              artifact_path: str = "tables") -> None:
    """Log a DataFrame as the artifact ``<artifact_path>/<name>.csv`` (or ``.parquet``).

    The index is written unless it is a plain ``RangeIndex``. Parquet keeps dtypes and list
    columns (e.g. predicted profiles); CSV is what a person opens.
    """
    import pandas as pd

    if fmt not in ("csv", "parquet"):
        raise ValueError(f"log_table: fmt = {fmt!r} is invalid: expected 'csv' or 'parquet'")
    fname = name if name.endswith(f".{fmt}") else f"{name}.{fmt}"
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / fname
        keep = not isinstance(df.index, pd.RangeIndex)
        df.to_csv(p, index=keep) if fmt == "csv" else df.to_parquet(p, index=keep)
        _client().log_artifact(_run_id(run_id), str(p), artifact_path)




def log_text(text: str, artifact_file: str, run_id: str | None = None) -> None:
    """Log ``text`` as the artifact ``artifact_file`` (e.g. ``"leaderboard/leaderboard.md"``)."""
    _client().log_text(_run_id(run_id), text, artifact_file)


def log_file(path: Path, artifact_path: str | None = None, run_id: str | None = None) -> None:
    """Log one file under ``artifact_path``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(path)
    _client().log_artifact(_run_id(run_id), str(path), artifact_path)


def list_artifacts(run_id: str, path: str | None = None) -> list[str]:
    """The artifact paths of a run under ``path`` (one level)."""
    return [a.path for a in _client().list_artifacts(run_id, path)]


def download_artifact(run_id: str, path: str, dst: Path) -> Path:
    """Download the artifact ``path`` (a file or folder) of ``run_id`` into the folder ``dst``; returns
    the local path.

    Artifacts of the local store are copied directly: MLflow's downloader runs a thread pool, which
    cannot start while the interpreter exits (a sweep is summarised at exit when a job failed).

    Raises
    ------
    FileNotFoundError
        Naming the run and the path when the run has no such artifact.
    """
    import shutil
    from urllib.parse import urlparse
    from urllib.request import url2pathname

    from mlflow.exceptions import MlflowException
    dst = Path(dst)
    dst.mkdir(parents=True, exist_ok=True)
    client = _client()
    try:
        uri = client.get_run(run_id).info.artifact_uri
    except MlflowException as err:
        raise FileNotFoundError(f"run {run_id} has no artifact {path!r} ({err})") from err
    if uri.startswith("file:"):
        src = Path(url2pathname(urlparse(uri).path)) / path
        if not src.exists():
            raise FileNotFoundError(f"run {run_id} has no artifact {path!r} (no {src})")
        out = dst / src.name
        if src.is_dir():
            shutil.copytree(src, out, dirs_exist_ok=True)
        else:
            shutil.copy2(src, out)
        return out
    try:
        return Path(client.download_artifacts(run_id, path, str(dst)))
    except (OSError, MlflowException) as err:
        raise FileNotFoundError(f"run {run_id} has no artifact {path!r} ({err})") from err
