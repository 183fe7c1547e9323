# hydra/launcher=dask: every job of a --multirun sweep on a Dask cluster (copacc.engine.launcher).
# A local cluster of n_workers processes when `address` is null, else the scheduler at `address`;
# at most one job per worker process at a time.
_target_: hydra_plugins.copacc_dask_launcher.dask_launcher.DaskLauncher
address: null            # tcp://host:8786: an existing cluster (`dask scheduler` / `dask worker --nthreads 1`)
n_workers: 2             # local cluster: worker processes, i.e. jobs at once
threads_per_worker: 1    # one thread each: the jobs' BLAS and torch do not oversubscribe the cores
memory_limit: auto       # per local worker (Dask's syntax); a worker over it is restarted, its job FAILED
allowed_failures: 0      # re-runs of a job whose worker process died (0: it comes back FAILED at once)
