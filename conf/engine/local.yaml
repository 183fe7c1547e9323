# A Dask cluster: local worker processes when `address` is null, else the scheduler at `address`
# (tcp://host:8786) -- the same fleet job then runs on many nodes. copacc.engine.Engine.
_target_: copacc.engine.Engine
backend: dask
address: null            # tcp://host:8786: an existing cluster (started with `dask scheduler` / `dask worker`)
n_workers: 2             # local cluster: worker processes
threads_per_worker: 1    # one thread each: BLAS and torch do not oversubscribe the cores
memory_limit: auto
progress: true
allowed_failures: 0      # re-runs of a task whose worker process died (0: it fails at once, KilledWorker);
                         # a cluster at `address` keeps its scheduler's distributed.scheduler.allowed-failures
malloc_trim_threshold: null   # glibc's adaptive default in the local workers (Dask's 65536 made the build 2.7x slower)
