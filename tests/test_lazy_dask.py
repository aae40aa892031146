"""xarray's dask checks without importing dask (mesofoam/core/lazy_dask.py): the same answers, and no
dask in a process that makes and writes Datasets of numpy arrays."""
import subprocess
import sys

import numpy as np
import pytest

from mesofoam.core import lazy_dask


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_a_dataset_made_and_written_loads_no_dask(tmp_path):
    out = _run(f"""
import sys, numpy as np, mesofoam, xarray as xr
from mesofoam.core.io import read_dataset, write_dataset
ds = xr.Dataset({{"a": (("t", "x"), np.ones((3, 2)))}}, coords={{"t": [0.0, 1.0, 2.0]}})
write_dataset(ds, {str(tmp_path / "a.nc")!r})
assert float(read_dataset({str(tmp_path / "a.nc")!r}).a.sum()) == 6.0
print(sorted(m for m in ("dask", "dask.array", "dask.base") if m in sys.modules))""")
    assert out == "[]"


def test_without_the_seed_xarray_would_load_dask():
    """The check above can fail: plain xarray imports dask for the same Dataset."""
    out = _run("""
import sys, numpy as np, xarray as xr
xr.Dataset({"a": ("x", np.ones(2))}, coords={"x": [0, 1]})
print("dask.array" in sys.modules or "dask" in sys.modules)""")
    assert out == "True"


def test_dask_arrays_are_still_dask_arrays_to_xarray():
    da = pytest.importorskip("dask.array")
    import xarray as xr
    from xarray.namedarray import pycompat, utils

    assert isinstance(pycompat._cached_duck_array_modules.get("dask"), lazy_dask._DaskModule)
    lazy = da.ones(6, chunks=2)
    arr = xr.DataArray(lazy, dims="x")
    assert arr.chunks == ((2, 2, 2),) and isinstance(arr.data, da.Array)  # not computed
    assert utils.is_duck_dask_array(lazy) and not utils.is_duck_dask_array(np.ones(2))
    assert isinstance(lazy, pycompat.array_type("dask")) and not isinstance(np.ones(2), pycompat.array_type("dask"))
    assert float((arr * 2).sum().compute()) == 12.0
    assert not lazy_dask.seed(pycompat)  # seeded once: a second call changes nothing
