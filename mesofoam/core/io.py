"""Datasets on disk: atomic netCDF writes and provenance attributes."""
from __future__ import annotations

import os
import platform
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from .errors import InputError


def provenance(**extra) -> dict:
    """Attributes that let a file explain itself: package versions and whatever the caller adds."""
    import scipy

    from .. import __version__

    attrs = {
        "mesofoam_version": __version__,
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "xarray_version": xr.__version__,
        "python_version": platform.python_version(),
    }
    for k, v in extra.items():
        attrs[k] = v if isinstance(v, (str, int, float, np.integer, np.floating)) else str(v)
    return attrs


def write_dataset(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write ``ds`` to netCDF atomically: a temporary file in the same folder, then ``os.replace``.

    A crash or Ctrl-C during the write leaves any earlier file at ``path`` untouched.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.exists():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create output folder {folder}: {exc.strerror}") from None
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        with _local_scheduler():  # a local file: never through a (possibly stale) Dask client
            ds.to_netcdf(tmp, engine="netcdf4")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _local_scheduler():
    """xarray takes its write lock from the current Dask scheduler; a distributed client left as the
    default (e.g. by a sweep in the same process) would make a plain local write go through it."""
    try:
        import dask
    except ImportError:  # pragma: no cover - dask is a dependency of the sweeps extra only
        import contextlib

        return contextlib.nullcontext()
    return dask.config.set(scheduler="synchronous")


def read_dataset(path: str | os.PathLike) -> xr.Dataset:
    """Open a netCDF Dataset fully into memory, with a one-line error if it cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            return ds.load()
    except Exception as exc:  # netCDF4 raises OSError/ValueError/RuntimeError variants
        raise InputError(f"cannot read {path} as a netCDF Dataset: {exc}") from None
