# Dask configuration for workers that run workbench campaigns (README, "A cluster over several
# machines").  Put this file in ~/.config/dask/ on each worker node, or point DASK_CONFIG at
# its folder, before starting `dask worker`.  Dask's nanny otherwise starts every worker with
# MALLOC_TRIM_THRESHOLD_=65536, under which a one-worker campaign ran 48 to 58 %
# slower (benchmarks/bench_campaign.py --dask-malloc); null removes it (glibc's default).
# One BLAS/OpenMP thread per worker process is kept.
distributed:
  nanny:
    pre-spawn-environ:
      MALLOC_TRIM_THRESHOLD_: null
      OMP_NUM_THREADS: 1
      MKL_NUM_THREADS: 1
      OPENBLAS_NUM_THREADS: 1
