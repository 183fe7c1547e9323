"""OmegaConf resolvers of copacc's configs, registered on ``import copacc``.

``${copacc.help:<command>}`` — :func:`command_help`: the ``--help`` of a command, from its schema in
:mod:`copacc.app_configs` (imported only when a help is asked for).

``${copacc.sweep_id:}`` — :func:`process_sweep_id`: one :func:`new_sweep_id` per process, the
identity of a multirun sweep (:mod:`copacc.run.sweep`). Every config composed in the process sees the
same value (two composes of one config are equal); a sweep's jobs in joblib workers see the value of
the process that launched them, because Hydra hands the workers the launcher's resolved values (as
for ``${now:}``). One sweep per process is what ``--multirun`` runs.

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

__all__ = ["new_sweep_id", "process_sweep_id", "command_help", "register_resolvers"]

_PROCESS_SWEEP_ID: list[str] = []


def new_sweep_id() -> str:
    """A new sweep identity: ``<pid in hex>-<8 random hex digits>`` (unique across processes and machines)."""
    return f"{os.getpid():x}-{secrets.token_hex(4)}"


def process_sweep_id() -> str:
    """This process's sweep identity (drawn on first use)."""
    if not _PROCESS_SWEEP_ID:
        _PROCESS_SWEEP_ID.append(new_sweep_id())
    return _PROCESS_SWEEP_ID[0]


def command_help(command: str) -> str:
    """A command's ``--help`` text, written from its typed schema (:func:`copacc.app_configs.help_text`);
    ``$`` doubled, as Hydra's help template (a :class:`string.Template`) wants."""
    from copacc.app_configs import help_text
    return help_text(str(command)).replace("$", "$$")


def register_resolvers() -> None:
    """Register ``${copacc.sweep_id:}`` and ``${copacc.help:<command>}`` with OmegaConf (idempotent; the
    commands' typed schemas are stored by the ``hydra_plugins.copacc_schemas`` plugin when Hydra starts)."""
    from omegaconf import OmegaConf
    if not OmegaConf.has_resolver("copacc.sweep_id"):
        OmegaConf.register_new_resolver("copacc.sweep_id", process_sweep_id, use_cache=True)
    if not OmegaConf.has_resolver("copacc.help"):
        OmegaConf.register_new_resolver("copacc.help", command_help)
