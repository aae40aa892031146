"""Files on disk: the one atomic write, netCDF Datasets, figures, and provenance attributes.

Every file mesofoam writes goes through :func:`atomic_path`: the content is written to a temporary
file in the destination folder, flushed to disk, then renamed over the destination (``os.replace``).
A crash, a Ctrl-C or a SIGKILL during the write leaves the earlier file untouched, never half a file.
"""
from __future__ import annotations

import contextlib
import errno
import os
import platform
import tempfile
from pathlib import Path

from .. import __version__
from .errors import InputError


def _folder(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.exists():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create output folder {folder}: {exc.strerror}") from None
    return folder


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp"):
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on any error it is removed
    and ``path`` is left as it was. A full disk, a read-only folder or a permission problem is one
    InputError line naming the file and the cause.

    ``suffix`` keeps the file type a writer infers from the name (``.png`` for matplotlib)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=_folder(path))
    except OSError as exc:
        raise InputError(_cannot_write(path, exc)) from None
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:  # the bytes on disk before the rename: a crash leaves old or new
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise InputError(_cannot_write(path, exc)) from None
    except BaseException:
        _remove(tmp)
        raise


def _remove(tmp) -> None:
    with contextlib.suppress(OSError):
        if os.path.exists(tmp):
            os.unlink(tmp)


def _cannot_write(path: Path, exc: OSError) -> str:
    cause = exc.strerror or type(exc).__name__
    kept = "; the earlier file there is unchanged" if path.exists() else "; nothing was written"
    return f"cannot write {path}: {cause}{kept}"


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode())


def write_dataset(ds, path: str | os.PathLike) -> Path:
    """Write an in-memory xarray Dataset to netCDF4 atomically.

    The file is what ``ds.to_netcdf(path, engine="netcdf4")`` writes, through xarray's netCDF4 store
    directly: ``to_netcdf`` first asks Dask which scheduler is active (importing dask.distributed, 0.3 s
    of every short command) and may then route the write through a distributed client left as the
    process default; a local file of arrays in memory needs neither."""
    with atomic_path(path) as tmp, _netcdf_errors():
        _dump_netcdf4(ds, tmp)
    return Path(path)


@contextlib.contextmanager
def _netcdf_errors():
    """A write the netCDF library cannot make (a full disk or a file size limit: it says only ``NetCDF: HDF
    error``, a RuntimeError) becomes an OSError, one line for :func:`atomic_path`."""
    try:
        yield
    except RuntimeError as exc:
        raise OSError(errno.EIO, f"{' '.join(str(exc).split())} (is the disk full?)") from None


def _dump_netcdf4(ds, path) -> None:
    try:
        from xarray.backends.common import ArrayWriter
        from xarray.backends.netCDF4_ import NETCDF4_PYTHON_LOCK, NetCDF4DataStore
        from xarray.backends.writers import dump_to_store
    except ImportError:  # another xarray layout: its public writer
        ds.to_netcdf(path, engine="netcdf4")
        return
    store = NetCDF4DataStore.open(str(path), mode="w", format="NETCDF4", lock=NETCDF4_PYTHON_LOCK)
    try:
        writer = ArrayWriter()
        dump_to_store(ds, store, writer)
        writer.sync()
    finally:
        store.close()


def write_variables(path: str | os.PathLike, variables: dict, attrs: dict | None = None) -> Path:
    """Write numeric arrays ``{name: (dims, data, attrs)}`` (floats and integers; dimension coordinates
    among them) with string or number attributes to netCDF4 atomically, without importing xarray: the
    file :func:`write_dataset` makes of ``xr.Dataset(variables, attrs=attrs)`` (floats carry xarray's
    default ``_FillValue`` NaN, integers none), for the short commands whose start-up xarray's import
    (0.3 s, pandas) would dominate. Other data (bool, strings, times: xarray encodes them) is refused."""
    with atomic_path(path) as tmp, _netcdf_errors():
        _dump_variables(variables, attrs or {}, tmp)
    return Path(path)


def _dump_variables(variables: dict, attrs: dict, path) -> None:
    import netCDF4
    import numpy as np

    with netCDF4.Dataset(str(path), mode="w", format="NETCDF4") as nc:
        for name, (dims, data, var_attrs) in variables.items():
            dims = (dims,) if isinstance(dims, str) else tuple(dims)
            data = np.asarray(data)
            if data.dtype.kind not in "fiu":
                raise ValueError(f"variable {name}: {data.dtype} data; write_variables takes floats and integers")
            if data.ndim != len(dims):
                raise ValueError(f"variable {name}: {data.ndim} axes but dimensions {dims}")
            for dim, n in zip(dims, data.shape):
                if dim not in nc.dimensions:
                    nc.createDimension(dim, n)
                elif len(nc.dimensions[dim]) != n:
                    raise ValueError(f"variable {name}: dimension {dim} has {len(nc.dimensions[dim])}, not {n}")
            fill = np.nan if data.dtype.kind == "f" else None
            var = nc.createVariable(name, data.dtype, dims, fill_value=fill)
            var.setncatts(var_attrs)
            var[...] = data
        nc.setncatts(attrs)


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically (format from the name of ``path``)."""
    path = Path(path)
    with atomic_path(path, suffix=path.suffix or ".png") as tmp:
        fig.savefig(tmp, dpi=dpi)
    return path


def read_dataset(path: str | os.PathLike):
    """Open a netCDF Dataset fully into memory, with a one-line error if it cannot be read."""
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            return ds.load()
    except Exception as exc:  # netCDF4 raises OSError/ValueError/RuntimeError variants
        raise InputError(f"cannot read {path} as a netCDF Dataset: {' '.join(str(exc).split())}") from None


def installed_version(name: str) -> str:
    """The installed version of distribution ``name`` without importing it: read from the name of its
    ``{name}-{version}.dist-info`` folder next to the package (the packaging spec's "Recording installed
    projects"), which spares ``importlib.metadata`` (≈ 15 ms of a short command); through
    ``importlib.metadata`` where that folder is not found or not unique."""
    import importlib.util

    spec = importlib.util.find_spec(name)
    if spec is not None and spec.submodule_search_locations:
        site = Path(next(iter(spec.submodule_search_locations))).parent
        prefix = name.replace("-", "_").lower() + "-"
        try:
            found = [e.name for e in os.scandir(site)
                     if e.name.lower().startswith(prefix) and e.name.endswith(".dist-info")]
        except OSError:  # not a folder (a package imported from a zip file)
            found = []
        if len(found) == 1:
            return found[0][len(prefix):-len(".dist-info")]
    from importlib.metadata import version

    return version(name)


def provenance(**extra) -> dict:
    """Attributes that let a file explain itself: package versions and whatever the caller adds."""
    import numpy as np
    import scipy

    attrs = {
        "mesofoam_version": __version__,
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "xarray_version": installed_version("xarray"),  # without importing it (0.3 s of a short command)
        "python_version": platform.python_version(),
    }
    for k, v in extra.items():
        attrs[k] = v if isinstance(v, (str, int, float, np.integer, np.floating)) else str(v)
    return attrs
