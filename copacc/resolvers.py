"""OmegaConf resolvers of copacc's configs, registered on ``import copacc``.

``${copacc.sweep_id:}`` — :func:`new_sweep_id`, drawn once per process (cached, like Hydra's
``${now:}``; a sweep's jobs, also in joblib workers, see the value of the process that launched them):
the identity of a multirun sweep (:mod:`copacc.run.sweep`).

Examples
--------
>>> import os
>>> a, b = new_sweep_id(), new_sweep_id()
>>> a != b and a.split("-")[0] == f"{os.getpid():x}"
True
"""

from __future__ import annotations

import os
import secrets

__all__ = ["new_sweep_id", "register_resolvers"]


def new_sweep_id() -> str:
    """A new sweep identity: ``<pid in hex>-<8 random hex digits>`` (unique across processes and machines)."""
    return f"{os.getpid():x}-{secrets.token_hex(4)}"


def register_resolvers() -> None:
    """Register ``${copacc.sweep_id:}`` with OmegaConf (idempotent)."""
    from omegaconf import OmegaConf
    if not OmegaConf.has_resolver("copacc.sweep_id"):
        OmegaConf.register_new_resolver("copacc.sweep_id", new_sweep_id, use_cache=True)
