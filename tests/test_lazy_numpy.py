"""numpy's f2py and testing left unloaded by scipy.sparse (mesofoam/core/lazy_numpy.py): not loaded in a
simulator's process until used, and the same modules when used."""
import subprocess
import sys

HEAVY = ("numpy.f2py.f2py2e", "numpy.testing._private.utils")


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_scipy_sparse_after_mesofoam_loads_none_of_them_until_used():
    out = _run(f"""
import sys, mesofoam, numpy as np, scipy.sparse, scipy.sparse.linalg
from mesofoam.calibrate.foam import equilibrium
print(sorted(m for m in {HEAVY!r} if m in sys.modules))
import numpy.testing as nt
nt.assert_allclose(np.ones(2), [1.0, 1.0])
print(float(np.ma.masked_array([1.0, 2.0], mask=[0, 1]).sum()), np.polynomial.Polynomial([1, 2])(2.0),
      callable(np.f2py.run_main), sys.modules["numpy.testing"] is np.testing)
print(all(m in sys.modules for m in {HEAVY!r}))""").splitlines()
    assert out == ["[]", "1.0 5.0 True True", "True"]


def test_without_the_hook_scipy_sparse_loads_them():
    """The check above can fail: plain scipy.sparse makes numpy's submodules real."""
    out = _run(f"import sys, numpy, scipy.sparse; print(all(m in sys.modules for m in {HEAVY!r}))")
    assert out == "True"


def test_defer_leaves_loaded_modules_alone():
    import numpy.testing  # noqa: F401  (loaded in this process)

    from mesofoam.core import lazy_numpy

    assert "testing" not in lazy_numpy.defer(("testing",))
    assert lazy_numpy.defer(("no_such_submodule",)) == []
