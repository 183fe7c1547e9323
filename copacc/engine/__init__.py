"""The distributed engine of copacc: independent tasks on a Dask cluster, keyed and resumable.

:mod:`~copacc.engine.engine` runs tasks (:class:`Engine`, local cluster or a scheduler address);
:mod:`~copacc.engine.tasks` keeps their results under keys of (unit, data fingerprint, config hash),
so a rerun after a crash computes only what is missing (:class:`TaskStore`, :func:`run_keyed`).
"""

from copacc.engine import engine, tasks
from copacc.engine.engine import *  # noqa: F403 - the package's API is its modules' __all__
from copacc.engine.tasks import *  # noqa: F403

__all__ = [*engine.__all__, *tasks.__all__]
