"""Commands start fast because reading a scene or a foam file loads none of the heavy machinery (the
timings themselves are measured by benchmarks/bench_startup.py, not here): before a command's first
line, no numba, xarray, scipy, dask or matplotlib is imported."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "xarray", "scipy", "dask", "distributed", "matplotlib", "pandas", "netCDF4", "pyfftw")


@pytest.mark.parametrize("code", [
    "import mesofoam.cli; mesofoam.cli.build_parser()",
    "import mesofoam.pipeline",
    f"import mesofoam.scene as s; [s.load(p) for p in {sorted(str(p) for p in (ROOT / 'runs').glob('*.toml'))!r}]",
    f"from mesofoam.commands.foam import load_foam; load_foam({str(ROOT / 'tests/data/evolver/voronoi_N400_s777.fe')!r})",
], ids=["cli", "the pipeline (run, calibrate, lattice)", "every scene of runs/", "a foam file"])
def test_nothing_heavy_before_the_first_line(code):
    probe = code + f"; import sys; print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip() == "[]", out
