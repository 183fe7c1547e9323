# Every task in this process, in order (the reference the cluster is measured against).
_target_: copacc.engine.Engine
backend: serial
address: null
n_workers: 1
threads_per_worker: 1
memory_limit: auto
progress: true
allowed_failures: 0      # (no cluster: a task that kills this process ends the job)
malloc_trim_threshold: null   # (no cluster: this process keeps the malloc it was started with)
