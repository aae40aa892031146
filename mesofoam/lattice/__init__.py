"""The mesoscale lattice: coarsening-driven two-state force dipoles with FFT Green's functions.

Modules: ``greens`` (Fourier kernels), ``fft`` (pyFFTW / numpy backends), ``kernels`` (numba kernels
with numpy references), ``events`` (Poisson process, orientation laws), ``effects`` (composable
effects), ``engine`` (orchestration, exact fast update), ``params`` (material parameters and the
calibration file), ``scene`` (the ``[lattice]`` scene table). See docs/lattice.md.
"""
