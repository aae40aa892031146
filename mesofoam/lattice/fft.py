"""FFT backends behind one small API, chosen by name: ``"pyfftw"`` (FFTW plans, threads) or ``"numpy"``.

A plan transforms a stack of real fields of shape ``(n, L, L)`` over the last two axes and owns its
buffers: fill ``plan.real``, call ``plan.forward()`` to get ``plan.spec`` (shape ``(n, L, L//2+1)``,
numpy convention, unnormalised); edit ``plan.spec`` in place, call ``plan.inverse()`` to get
``plan.real`` back (normalised by 1/L², as ``numpy.fft.irfft2``). ``inverse`` may overwrite ``spec``.

Every plan made is counted in ``PLANS_MADE`` (so a test can show that a mean-field run makes none).

FFTW's plans (``effort``): ``"wisdom"``, the default, takes the plans measured for the lattice's
transforms (two real L × L fields, L a power of two from 32 to 4096, float64 and float32, one thread) from
the wisdom shipped with mesofoam (``fftw_wisdom.json``, made by :func:`write_wisdom`: ``make wisdom``),
and FFTW's estimate for any other transform: the same plan in every process, so the same seed gives the
same bits, and at L = 1024 a forward and inverse transform pair takes 21 ms instead of 32 with the
estimate. ``"estimate"`` forgets that wisdom and plans by FFTW's estimate alone (the plans before the
wisdom, the benchmarks' baseline); ``"measure"`` and ``"patient"`` time candidate plans in the process
(faster or not, but separate runs may then differ in their last bits). FFTW rejects wisdom of another
FFTW version; then ``"wisdom"`` is FFTW's estimate (``WISDOM["loaded"]`` says which). The wisdom counts
as taken only if both its double and single precision parts are (a part alone is not the shipped plans).
"""
from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np

from mesofoam.core.io import atomic_path

BACKENDS: dict[str, type] = {}
PLANS_MADE = [0]


def register_backend(name):
    def deco(cls):
        cls.name = name
        BACKENDS[name] = cls
        return cls
    return deco


def _complex_of(dtype):
    return np.complex64 if np.dtype(dtype) == np.float32 else np.complex128


@register_backend("numpy")
class NumpyPlan:
    """numpy.fft fallback (single threaded; float32 is computed in float64 and cast back)."""

    def __init__(self, n: int, L: int, dtype=np.float64, threads: int = 1, effort: str = "wisdom"):
        self.real = np.zeros((n, L, L), dtype=dtype)
        self.spec = np.zeros((n, L, L // 2 + 1), dtype=_complex_of(dtype))
        self.L = L

    def forward(self):
        self.spec[...] = np.fft.rfft2(self.real)
        return self.spec

    def inverse(self):
        self.real[...] = np.fft.irfft2(self.spec, s=(self.L, self.L))
        return self.real


#: the shipped FFTW wisdom (module docstring) and what FFTW holds in this process: ``state`` "none" (no
#: wisdom), "shipped" (the file's, and only plans made from it since) or "measured" (plans timed in this
#: process since: "measure", "patient", :func:`write_wisdom`); ``loaded``: the file was taken (False: never
#: asked for, forgotten, or rejected by this FFTW)
WISDOM_FILE = Path(__file__).with_name("fftw_wisdom.json")
WISDOM = {"state": "none", "loaded": False}
#: FFTW's planner and its wisdom are one global state: planning, forgetting and importing hold this lock
_PLANNER = threading.RLock()
#: the transforms whose plans the shipped wisdom holds (:func:`write_wisdom`)
WISDOM_SIZES = tuple(2 ** k for k in range(5, 13))
WISDOM_DTYPES = (np.float64, np.float32)


def _forget() -> None:
    import pyfftw

    pyfftw.forget_wisdom()
    WISDOM.update(state="none", loaded=False)


def _wisdom(effort: str) -> None:
    """FFTW's wisdom as ``effort`` needs it (``_PLANNER`` held): the shipped one alone for ``"wisdom"``, none
    for ``"estimate"``, whatever it is for the timed efforts (which make it "measured")."""
    import pyfftw

    if effort == "estimate" and WISDOM["state"] != "none":
        _forget()
    elif effort == "wisdom" and WISDOM["state"] != "shipped":
        _forget()
        try:
            w = json.loads(WISDOM_FILE.read_text())
            ok = pyfftw.import_wisdom(tuple(w[k].encode("ascii") for k in ("double", "single", "longdouble")))
        except (OSError, ValueError, KeyError):
            ok = (False, False)
        WISDOM.update(state="shipped" if all(ok[:2]) else "none", loaded=all(ok[:2]))
        if not WISDOM["loaded"]:
            _forget()  # a part taken is no better defined than none
    elif effort in ("measure", "patient"):
        WISDOM.update(state="measured")


def write_wisdom(path: Path = WISDOM_FILE, sizes=WISDOM_SIZES, dtypes=WISDOM_DTYPES) -> dict:
    """Measure FFTW plans (FFTW_MEASURE, one thread) for two real L × L fields at every L of ``sizes`` and
    dtype of ``dtypes`` and write the wisdom to ``path`` (JSON, atomically); returns what was written.
    Forgets the process's wisdom first, so the file holds these plans only."""
    import pyfftw

    with _PLANNER:
        _forget()
        for L in sizes:
            for dtype in dtypes:
                PyFFTWPlan(2, L, dtype, threads=1, effort="measure")
        double, single, longdouble = (w.decode("ascii") for w in pyfftw.export_wisdom())
    out = {"fftw": double.split()[0].lstrip("("), "sizes": list(sizes),
           "dtypes": [np.dtype(d).name for d in dtypes], "threads": 1,
           "double": double, "single": single, "longdouble": longdouble}
    with atomic_path(Path(path)) as tmp:
        Path(tmp).write_text(json.dumps(out, indent=1) + "\n")
        Path(tmp).chmod(0o644)  # package data: readable by all
    return out


@register_backend("pyfftw")
class PyFFTWPlan:
    """FFTW plans through pyFFTW, with ``threads`` threads; ``effort``: whose plans (module docstring)."""

    EFFORTS = {"wisdom": "FFTW_ESTIMATE", "estimate": "FFTW_ESTIMATE", "measure": "FFTW_MEASURE",
               "patient": "FFTW_PATIENT"}

    def __init__(self, n: int, L: int, dtype=np.float64, threads: int = 1, effort: str = "wisdom"):
        import pyfftw

        if effort not in self.EFFORTS:
            raise ValueError(f"unknown FFTW effort {effort!r}; allowed: {', '.join(self.EFFORTS)}")
        self.real = pyfftw.empty_aligned((n, L, L), dtype=dtype)
        self.spec = pyfftw.empty_aligned((n, L, L // 2 + 1), dtype=_complex_of(dtype))
        flags = (self.EFFORTS[effort],)
        with _PLANNER:  # the wisdom this effort needs, and nobody changing it while these plans are made
            _wisdom(effort)
            self._fwd = pyfftw.FFTW(self.real, self.spec, axes=(-2, -1), direction="FFTW_FORWARD",
                                    flags=flags, threads=threads)
            self._inv = pyfftw.FFTW(self.spec, self.real, axes=(-2, -1), direction="FFTW_BACKWARD",
                                    flags=flags + ("FFTW_DESTROY_INPUT",), threads=threads)
        self.real[...] = 0  # MEASURE planning scribbles on the buffers
        self.spec[...] = 0

    def forward(self):
        self._fwd()
        return self.spec

    def inverse(self):
        self._inv()  # normalise_idft=True by default: matches numpy.fft.irfft2
        return self.real


def available() -> list[str]:
    """Backend names that can be used here (pyFFTW only if it imports)."""
    names = []
    for name in BACKENDS:
        if name == "pyfftw":
            try:
                import pyfftw  # noqa: F401
            except ImportError:
                continue
        names.append(name)
    return names


def make_plan(backend: str, n: int, L: int, dtype=np.float64, threads: int = 1,
              effort: str = "wisdom"):
    """A plan for ``n`` real L×L fields with the named backend (see module doc)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown FFT backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    PLANS_MADE[0] += 1
    return BACKENDS[backend](n, L, dtype=dtype, threads=threads, effort=effort)
