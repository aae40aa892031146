"""xarray without its dask import: ``isinstance(x, dask.array.Array)`` answered without loading dask.

For every numpy array it wraps (each ``Variable`` it makes), xarray asks whether the array is a dask
array, and answers the first time by importing ``dask.array``: 0.2–0.45 s of every process that makes a
Dataset (dask.array loads pandas, scipy.sparse and scipy.fft), also in the commands where no dask array
can exist (``mesofoam foam relax``: a fifth of the whole command). An object can only be a dask array if
``dask.array`` has been imported, so the check is answered exactly by looking in ``sys.modules`` first.

The same holds for xarray's second question, "is this a dask collection?" (``dask.base`` asks for a
``__dask_graph__`` method): an object without one is answered False at once, any other is asked of dask.

``register()`` (called once by ``mesofoam/__init__.py``) puts both answers in place when
``xarray.namedarray.pycompat`` loads (a one-shot import hook), or at once if it is already loaded: the
dask entry of xarray's cache of duck-array modules (its type; the version is read from the package
metadata) and ``xarray.namedarray.utils.is_dask_collection``. If xarray's internals change, nothing is
replaced and xarray probes as before.
"""
from __future__ import annotations

import importlib.util
import sys

TARGET = "xarray.namedarray.pycompat"


class _DaskArrayMeta(type):
    def __instancecheck__(cls, obj) -> bool:
        mod = sys.modules.get("dask.array")
        return mod is not None and isinstance(obj, mod.Array)

    def __subclasscheck__(cls, sub) -> bool:
        mod = sys.modules.get("dask.array")
        return mod is not None and issubclass(sub, mod.Array)


class DaskArray(metaclass=_DaskArrayMeta):
    """Stands for ``dask.array.Array`` in ``isinstance`` checks, without importing dask."""


class _DaskModule:
    """What xarray's ``DuckArrayModule("dask")`` holds, with the module itself left unloaded."""

    module = None
    available = True
    type = (DaskArray,)

    def __init__(self, version):
        self.version = version


def seed(pycompat) -> bool:
    """Put the lazy dask answers in place (``pycompat``: xarray's loaded module); False if not done."""
    cache = getattr(pycompat, "_cached_duck_array_modules", None)
    if not isinstance(cache, dict) or "dask" in cache or importlib.util.find_spec("dask") is None:
        return False
    try:
        from importlib.metadata import version

        from packaging.version import Version

        cache["dask"] = _DaskModule(Version(version("dask")))
    except Exception:  # no metadata or no packaging: leave xarray's own probe
        return False
    utils = sys.modules.get("xarray.namedarray.utils")
    probe = getattr(utils, "is_dask_collection", None)
    if callable(probe) and not getattr(probe, "lazy", False):
        def is_dask_collection(x) -> bool:
            return hasattr(x, "__dask_graph__") and probe(x)

        is_dask_collection.lazy = True
        utils.is_dask_collection = is_dask_collection
    return True


class _Hook:
    """A one-shot finder on ``sys.meta_path`` that runs :func:`seed` once xarray's module has loaded."""

    def find_spec(self, name, path=None, target=None):
        if name != TARGET:
            return None
        # one shot (a new list: the import system is iterating the old one); the real finders find the module
        sys.meta_path = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(name)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        real = loader.exec_module

        def exec_module(module):
            real(module)
            seed(module)

        loader.exec_module = exec_module
        return spec


def register() -> None:
    """Seed xarray's cache now if xarray is loaded, else when it loads."""
    if TARGET in sys.modules:
        seed(sys.modules[TARGET])
    elif not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())
