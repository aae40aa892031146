"""The LocalCluster workers of mesofoam.core.parallel run with a plain process's allocator and one BLAS
thread: distributed's default MALLOC_TRIM_THRESHOLD_ turns glibc's adaptive mmap threshold off, which put
12 % of a calibration run in page faults (docs/benchmarks.md)."""
import os

from mesofoam.core import parallel


def _worker_view():
    return {"pid": os.getpid(),
            **{k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}}


def test_local_cluster_workers_keep_the_adaptive_allocator_and_one_blas_thread(monkeypatch):
    # as an earlier cluster's Nanny leaves it in this process's environment
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    with parallel.client(1) as cl:
        env = cl.submit(_worker_view, pure=False).result()
    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == "65536"  # this process's own environment is left as it was
    assert env["pid"] != os.getpid(), env  # ran in a worker process
    assert env["MALLOC_TRIM_THRESHOLD_"] is None, env
    assert env["OPENBLAS_NUM_THREADS"] == "1" and env["OMP_NUM_THREADS"] == "1", env
