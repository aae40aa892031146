"""Bubble-scale speed: mesofoam against Surface Evolver on the same foam, in one run; scaling with N.

    .venv/bin/python -m benchmarks.bench_foam [--sizes 100,400,1000,2000]

1. Relax the 400-bubble reference foam from its raw datafile: mesofoam (Newton, exact arcs, T1s) and
   evolver-nox-d with the reference recipe (tests/data/evolver/README.md), same input file,
   wall time and final energy of each, ratio of times; and the whole command a user types,
   ``mesofoam foam relax FILE --out X.nc`` (start-up, reading, relaxing, writing the netCDF), against
   the whole Evolver process.
2. Time and peak resident memory of relaxing equal-area Voronoi foams of N bubbles from the raw
   Voronoi start, each in a fresh subprocess (ru_maxrss).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REF = Path(__file__).resolve().parents[1] / "tests" / "data" / "evolver"
RECIPE = ['read "relax_t1.cmd"', 'read "dump_state.cmd"', "run_all", "quadratic", "quiet on", "relax_t1",
          "hessian_seek", "g 500", "hessian_seek", "hessian_seek", "quiet off", "dump_state", "q", "q"]


def evolver_relax(datafile: Path) -> tuple[float, float]:
    exe = shutil.which("evolver-nox-d")
    if exe is None:
        return float("nan"), float("nan")
    t = time.perf_counter()
    out = subprocess.run([exe, "-x", str(datafile)], input="\n".join(RECIPE) + "\n", capture_output=True,
                         text=True, cwd=datafile.parent, timeout=600).stdout
    dt = time.perf_counter() - t
    m = re.search(r"^ENERGY ([-+0-9.eE]+)", out, re.M)
    return dt, float(m.group(1)) if m else float("nan")


def mesofoam_relax(datafile: Path, repeat: int = 3) -> tuple[float, float]:
    from mesofoam.calibrate.foam.evolver_io import read_datafile
    from mesofoam.calibrate.foam.geometry import energy
    from mesofoam.calibrate.foam.relax import relax

    best = float("inf")
    for _ in range(repeat):
        f = read_datafile(datafile)
        t = time.perf_counter()
        relax(f)
        best = min(best, time.perf_counter() - t)
    return best, energy(f)


def mesofoam_command(datafile: Path, repeat: int = 3) -> float:
    """Best wall time (s) of the whole ``mesofoam foam relax`` command, in a fresh process each time."""
    import tempfile

    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "mesofoam", "foam", "relax", str(datafile), "--out",
                            str(Path(tmp) / f"r{i}.nc")], check=True, capture_output=True)
            best = min(best, time.perf_counter() - t)
    return best


_CHILD = """
import json, resource, sys, time
from mesofoam.calibrate.foam.generate import voronoi_foam
from mesofoam.calibrate.foam.relax import relax
n = int(sys.argv[1])
f = voronoi_foam(n, 1)
t = time.perf_counter()
try:
    r = relax(f); ok = True; t1 = len(r.t1s)
except Exception as exc:
    ok = False; t1 = -1
print(json.dumps({"n": n, "seconds": time.perf_counter() - t, "ok": ok, "t1s": t1,
                  "peak_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def scaling(sizes):
    rows = []
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", _CHILD, str(n)], capture_output=True, text=True, timeout=3600)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        print(rows[-1], flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="100,400,1000,2000")
    a = ap.parse_args(argv)
    fe = REF / "voronoi_N400_s777.fe"
    te, ee = evolver_relax(fe)
    tm, em = mesofoam_relax(fe)
    print(f"N=400 reference from raw datafile: Evolver {te:.2f} s (E = {ee:.6f}), mesofoam {tm:.3f} s "
          f"(E = {em:.6f}); mesofoam/Evolver time ratio {tm / te:.4f} (speed-up {te / tm:.1f}x)")
    tc = mesofoam_command(fe)
    print(f"N=400, the whole command `mesofoam foam relax` (best of 3, fresh processes): {tc:.3f} s; "
          f"speed-up over the Evolver process {te / tc:.1f}x")
    scaling([int(s) for s in a.sizes.split(",")])


if __name__ == "__main__":
    main()
