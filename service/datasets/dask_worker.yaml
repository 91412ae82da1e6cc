# Dask settings for the workers that run gearcm dataset jobs. The Docker image installs this file as
# /etc/dask/gearcm.yaml, so `dask worker` (docker-compose.yml) reads it; LocalCluster tests and benchmarks
# apply it through service.datasets.executor.local_cluster. Measured with benchmarks/bench_datasets.py on
# 2 cores (worker CPU per 1 s signal, pool vs Dask, same run): with Dask's defaults the Dask workers
# spent about 20 % more CPU per signal than the process pool, and reached 0.68 of its throughput.
distributed:
  worker:
    profile:
      # the statistical profiler samples every worker thread's stack every 10 ms; off: +16 % throughput
      enabled: false
  nanny:
    pre-spawn-environ:
      # Dask sets MALLOC_TRIM_THRESHOLD_=65536, which also pins glibc's mmap threshold: every array of
      # 128 kB or more (a 1 s, 20 kHz channel is 160 kB) is then mapped and unmapped on each use and
      # page-faulted back. Unset, the workers' CPU per signal equals the pool's.
      MALLOC_TRIM_THRESHOLD_: null
