"""scipy without numpy's test and build tools: two numpy submodules nobody here uses left unloaded until used.

scipy's array-API layer (``scipy._lib.array_api_compat.numpy``, loaded by ``import scipy.sparse``) copies
every public attribute of numpy with ``hasattr`` over ``dir(numpy)``, and numpy makes its lazy submodules
real on that first look: ``numpy.f2py`` (the Fortran wrapper generator, 52 ms) and ``numpy.testing`` (39
ms) are ≈ 0.09 s of every process that uses scipy.sparse (the bubble-scale simulator), an eighth of the
whole ``mesofoam foam relax`` command. Neither is used by mesofoam's code. (``numpy.ma`` and
``numpy.polynomial``, 23 ms together, stay as they are: netCDF4 reads into masked arrays, possibly from a
Dask worker's threads, and Python 3.11's lazy loader is not safe to trigger from two threads at once.)

``register()`` (called once by ``mesofoam/__init__.py``) puts a one-shot finder on ``sys.meta_path``: just
before that scipy module loads (numpy is loaded by then), each of :data:`SUBMODULES` not yet imported is
entered in ``sys.modules`` as a module of the standard library's ``importlib.util.LazyLoader``, which
runs the module's code at its first attribute access. So ``numpy.testing.assert_allclose`` and
``numpy.f2py.run_main`` work as before, loaded when first used; only the load is deferred.
"""
from __future__ import annotations

import importlib.util
import sys

TARGET = "scipy._lib.array_api_compat.numpy"
SUBMODULES = ("f2py", "testing")


def defer(names=SUBMODULES) -> list[str]:
    """Enter numpy's ``names`` not yet imported as lazily loaded modules; returns those deferred."""
    numpy = sys.modules.get("numpy")
    done = []
    if numpy is None:
        return done
    for short in names:
        name = f"numpy.{short}"
        if name in sys.modules:
            continue
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)  # arms the lazy load; the module's code runs at first use
        setattr(numpy, short, module)  # as the import system does for a loaded submodule
        done.append(short)
    return done


class _Hook:
    """A one-shot finder that defers numpy's submodules when scipy's array-API copy of numpy is found."""

    def find_spec(self, name, path=None, target=None):
        if name == TARGET:
            # a new list: the import system is iterating the old one (removing from it would skip a finder)
            sys.meta_path = [f for f in sys.meta_path if f is not self]
            defer()
        return None  # the real finders find the module


def register() -> None:
    """Defer numpy's submodules before scipy's array-API layer loads (at once if it has loaded: nothing)."""
    if TARGET not in sys.modules and not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())
