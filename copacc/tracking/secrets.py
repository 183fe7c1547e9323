"""Credentials never reach the store: passwords in URLs are masked in every param, tag and config file.

A search's ``hparams_search.storage`` (``postgresql://user:password@host/db``), a tracking URI or a
data source can hold a password. Whatever copacc writes to MLflow — params (:func:`copacc.tracking.flatten`),
tags, run names and the ``.hydra`` folder logged with a run (:func:`copacc.tracking.log_dir`) — goes
through :func:`mask_credentials` first: the user name stays (it says *which* account), the password
becomes ``***``. Query-string secrets (``?password=...``, ``?token=...``, ``?secret=...``,
``?api_key=...``) are masked the same way.

Examples
--------
>>> mask_credentials("postgresql://optuna:s3cret@db:5432/study")
'postgresql://optuna:***@db:5432/study'
>>> mask_credentials("storage: mysql+pymysql://u:p%40ss@h/x?charset=utf8&password=p2")
'storage: mysql+pymysql://u:***@h/x?charset=utf8&password=***'
>>> mask_credentials("sqlite:///mlruns/optuna.db")   # nothing to hide
'sqlite:///mlruns/optuna.db'
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

__all__ = ["MASK", "mask_credentials", "has_credentials", "masked_copy"]

MASK = "***"

# scheme://user:password@  — the password may hold anything but '@', '/' and whitespace
_USERINFO = re.compile(r"(?P<head>[A-Za-z][A-Za-z0-9+.-]*://[^:/@\s'\"]*):(?P<pw>[^@/\s'\"]+)@")
_QUERY = re.compile(r"(?P<head>[?&;](?:password|passwd|pwd|token|secret|api_key|apikey|access_key)=)"
                    r"(?P<pw>[^&;\s'\"]+)", re.IGNORECASE)


def mask_credentials(text: str) -> str:
    """``text`` with every URL password (and query-string secret) replaced by ``***``."""
    if "://" not in text and "=" not in text:
        return text
    out = _USERINFO.sub(lambda m: f"{m['head']}:{MASK}@" if m["pw"] != MASK else m[0], text)
    return _QUERY.sub(lambda m: f"{m['head']}{MASK}", out)


def has_credentials(text: str) -> bool:
    """Whether ``text`` holds something :func:`mask_credentials` would mask."""
    return mask_credentials(text) != text


def masked_copy(src: Path, dst: Path) -> Path:
    """Copy the folder ``src`` to ``dst`` with credentials masked in its text files (YAML, JSON, logs).

    Binary files are copied unchanged. Returns ``dst``.
    """
    src, dst = Path(src), Path(dst)
    for p in sorted(src.rglob("*")):
        q = dst / p.relative_to(src)
        if p.is_dir():
            q.mkdir(parents=True, exist_ok=True)
            continue
        q.parent.mkdir(parents=True, exist_ok=True)
        try:
            text = p.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            shutil.copy2(p, q)
            continue
        q.write_text(mask_credentials(text), encoding="utf-8")
    return dst
