"""The FFTW wisdom shipped with the lattice (``fft_effort = "wisdom"``, the default): this FFTW takes it,
its plans compute the same transform as numpy, they give the same bits in every process (same seed, same
result) whatever the process planned before, they are not FFTW's estimate, and asking for the estimate
forgets them (the benchmarks' baseline)."""
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pyfftw")
from mesofoam.lattice import fft  # noqa: E402

L = 1024  # a size whose measured plan is not FFTW's estimate (the test below shows it)

_RUN = """
import hashlib, sys, numpy as np
from mesofoam.lattice import fft
for effort in sys.argv[1:]:
    p = fft.make_plan("pyfftw", 2, {L}, np.float64, 1, effort)
    p.real[...] = np.random.default_rng(7).normal(size=p.real.shape)
    p.forward()
    print(effort, fft.WISDOM["loaded"], hashlib.sha256(p.spec.tobytes()).hexdigest())
"""


def _hashes(*efforts):
    out = subprocess.run([sys.executable, "-c", _RUN.format(L=L), *efforts], capture_output=True,
                         text=True, check=True).stdout.split("\n")
    return [tuple(line.split()) for line in out if line]


def test_the_shipped_wisdom_holds_the_lattice_transforms_and_this_fftw_takes_it():
    w = json.loads(fft.WISDOM_FILE.read_text())
    assert w["sizes"] == list(fft.WISDOM_SIZES) and w["dtypes"] == ["float64", "float32"]
    assert w["double"].startswith(f"({w['fftw']} fftw_wisdom")
    fft.make_plan("pyfftw", 2, 64, np.float64, 1, "wisdom")
    assert fft.WISDOM["loaded"]  # a new FFTW would reject it: then `make wisdom`


@pytest.mark.parametrize("dtype, tol", [(np.float64, 1e-12), (np.float32, 1e-5)])
def test_wisdom_plans_compute_numpys_transform(dtype, tol):
    rng = np.random.default_rng(3)
    p = fft.make_plan("pyfftw", 2, 256, dtype, 1, "wisdom")
    x = rng.normal(size=(2, 256, 256))
    p.real[...] = x
    assert np.allclose(p.forward(), np.fft.rfft2(x), atol=tol * 256 * 256)
    p.inverse()
    assert np.allclose(p.real, x, atol=tol * 10)


def test_wisdom_plans_give_the_same_bits_in_every_process_and_estimate_forgets_them():
    a = _hashes("wisdom", "estimate", "wisdom")  # one process: wisdom, then estimate, then wisdom again
    b = _hashes("wisdom")
    c = _hashes("estimate")
    assert a[0] == b[0] == ("wisdom", "True", b[0][2])  # the same plan in two processes
    assert a[1] == c[0] == ("estimate", "False", c[0][2])  # estimate after wisdom: FFTW's own estimate
    assert a[2] == b[0]  # and the wisdom comes back
    assert b[0][2] != c[0][2]  # the measured plan is another plan (else this test would show nothing)
    d = _hashes("measure", "estimate", "wisdom")  # plans timed in the process are forgotten as well
    assert d[1] == c[0] and d[2] == b[0]
    assert _hashes("measure", "wisdom")[1] == b[0]  # also with no estimate between


def test_write_wisdom_writes_the_measured_plans_atomically(tmp_path):
    out = tmp_path / "w.json"
    w = fft.write_wisdom(out, sizes=(32,), dtypes=(np.float64,))
    assert json.loads(out.read_text()) == w and w["sizes"] == [32]
    assert "fftw_wisdom" in w["double"] and not fft.WISDOM["loaded"]
    assert [p.name for p in tmp_path.iterdir()] == ["w.json"]
    assert out.stat().st_mode & 0o777 == 0o644
