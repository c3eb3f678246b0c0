# Dask configuration for the workers of a campaign cluster (manual: "Monte Carlo campaigns"):
#   DASK_CONFIG=config/dask_worker.yaml dask worker tcp://head:8786 --nthreads 1 --nworkers N
# Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in each worker, which returns freed temporaries to
# the kernel and freezes glibc's mmap threshold at 128 KiB: the batched simulator's arrays then
# page-fault at every step (a third of a worker's CPU here). Large thresholds keep them in the heap.
distributed:
  nanny:
    pre-spawn-environ:
      MALLOC_TRIM_THRESHOLD_: 268435456
      MALLOC_MMAP_THRESHOLD_: 268435456
      OMP_NUM_THREADS: 1
      OPENBLAS_NUM_THREADS: 1
      MKL_NUM_THREADS: 1
