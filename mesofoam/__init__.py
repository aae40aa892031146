"""mesofoam: creep of coarsening liquid foams, from T1 force dipoles to a mesoscale lattice.

Subpackages: ``mesofoam.lattice`` (FFT force-dipole lattice), ``mesofoam.core.io`` (Datasets, netCDF),
``mesofoam.cli`` (the ``mesofoam`` command). The bubble-scale simulator is ``mesofoam.calibrate`` (the repository's calibrate/ folder).
"""

import os as _os

# The simulators' dense linear algebra is on short vectors (GMRES, norms): BLAS threads gain nothing and,
# spinning while the other core is busy (a sweep's second worker, PARDISO), made each vector product
# 100× slower (a 5 000-bubble creep run, 5 T1s: 106 s with two BLAS threads, 48 s with one). One thread unless the
# user chose otherwise; takes effect when numpy is first imported after this package.
for _v in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_v, "1")

__version__ = "0.1.0"

# xarray's "is this a dask array?" answered without importing dask (0.2-0.45 s a process; core/lazy_dask.py).
from .core import lazy_dask as _lazy_dask  # noqa: E402
# numpy's f2py and testing loaded only when used, not by scipy.sparse (0.09 s; core/lazy_numpy.py).
from .core import lazy_numpy as _lazy_numpy  # noqa: E402

_lazy_dask.register()
_lazy_numpy.register()
