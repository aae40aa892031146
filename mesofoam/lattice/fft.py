"""FFT backends behind one small API, chosen by name: ``"pyfftw"`` (FFTW plans, threads) or ``"numpy"``.

A plan transforms a stack of real fields of shape ``(n, L, L)`` over the last two axes and owns its
buffers: fill ``plan.real``, call ``plan.forward()`` to get ``plan.spec`` (shape ``(n, L, L//2+1)``,
numpy convention, unnormalised); edit ``plan.spec`` in place, call ``plan.inverse()`` to get
``plan.real`` back (normalised by 1/L², as ``numpy.fft.irfft2``). ``inverse`` may overwrite ``spec``.

Every plan made is counted in ``PLANS_MADE`` (so a test can show that a mean-field run makes none).
"""
from __future__ import annotations

import numpy as np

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

    def __init__(self, n: int, L: int, dtype=np.float64, threads: int = 1, effort: str = "estimate"):
        self.real = np.zeros((n, L, L), dtype=dtype)
        self.spec = np.zeros((n, L, L // 2 + 1), dtype=_complex_of(dtype))
        self.L = L

    def forward(self):
        self.spec[...] = np.fft.rfft2(self.real)
        return self.spec

    def inverse(self):
        self.real[...] = np.fft.irfft2(self.spec, s=(self.L, self.L))
        return self.real


@register_backend("pyfftw")
class PyFFTWPlan:
    """FFTW plans through pyFFTW, with ``threads`` threads; ``effort`` is FFTW's planner rigour."""

    EFFORTS = {"estimate": "FFTW_ESTIMATE", "measure": "FFTW_MEASURE", "patient": "FFTW_PATIENT"}

    def __init__(self, n: int, L: int, dtype=np.float64, threads: int = 1, effort: str = "estimate"):
        import pyfftw

        if effort not in self.EFFORTS:
            raise ValueError(f"unknown FFTW effort {effort!r}; allowed: {', '.join(self.EFFORTS)}")
        self.real = pyfftw.empty_aligned((n, L, L), dtype=dtype)
        self.spec = pyfftw.empty_aligned((n, L, L // 2 + 1), dtype=_complex_of(dtype))
        flags = (self.EFFORTS[effort],)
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
              effort: str = "estimate"):
    """A plan for ``n`` real L×L fields with the named backend (see module doc)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown FFT backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    PLANS_MADE[0] += 1
    return BACKENDS[backend](n, L, dtype=dtype, threads=threads, effort=effort)
