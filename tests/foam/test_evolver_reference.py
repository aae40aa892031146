"""Cross-checks against Surface Evolver: the reference foams of tests/data/evolver and a live run."""
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mesofoam.calibrate.foam.equilibrium import solve
from mesofoam.calibrate.foam.evolver_io import read_datafile, read_dump, write_datafile
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.geometry import energy, von_neumann_residual
from mesofoam.calibrate.foam.relax import relax

REF = Path(__file__).resolve().parents[1] / "data" / "evolver"  # tests/data/evolver/README.md
EVOLVER = shutil.which("evolver-nox-d")
NAMES = ["voronoi_N100_s424242", "voronoi_N400_s777"]


def _reference(name):
    lines = (REF / f"{name}.relaxed.txt").read_text().splitlines()
    E = float(lines[0].split()[1])
    p = np.array([float(ln.split()[3]) for ln in lines if ln.startswith("BODY")])
    return E, p


@pytest.mark.parametrize("name", NAMES)
def test_relaxed_from_dump_matches_evolver(name):
    E_ref, p_ref = _reference(name)
    f = read_dump(REF / f"{name}.relaxed.dmp")
    solve(f)
    assert energy(f) == pytest.approx(E_ref, rel=1e-8)
    dp = (f.pressure - f.pressure.mean()) - (p_ref - p_ref.mean())  # pressures up to a constant
    assert np.abs(dp).max() < 1e-6
    assert np.abs(von_neumann_residual(f)).max() < 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_relaxed_from_raw_datafile_close_to_evolver(name):
    E_ref, _ = _reference(name)
    f = read_datafile(REF / f"{name}.fe")
    relax(f)
    # different T1 histories give different local minima: E/N within 0.5 % of Evolver's
    assert abs(energy(f) - E_ref) / E_ref < 5e-3


@pytest.mark.evolver
@pytest.mark.skipif(EVOLVER is None, reason="evolver-nox-d (Debian package evolver-nox) not installed")
def test_live_evolver_relaxes_our_equilibrium_to_the_same_energy(tmp_path):
    """mesofoam's equilibrium, handed to Evolver (circular arcs, no T1s), stays at the same energy."""
    f = voronoi_foam(60, 2024, areas="voronoi")
    relax(f)
    E_ours = energy(f)
    path = write_datafile(f, tmp_path / "ours.fe")
    cmds = ["quiet on", "g 200", "hessian_seek", "hessian_seek", "g 200", "quiet off",
            'printf "ENERGY %.17g\\n", total_energy', "q", "q"]
    out = subprocess.run([EVOLVER, "-x", str(path)], input="\n".join(cmds) + "\n", capture_output=True,
                         text=True, timeout=120).stdout
    m = re.search(r"^ENERGY ([-+0-9.eE]+)\s*$", out, re.M)
    assert m, out[-2000:]
    assert float(m.group(1)) == pytest.approx(E_ours, rel=1e-8)
