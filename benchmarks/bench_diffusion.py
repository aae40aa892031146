"""Coarsening over one interval: mesofoam against Surface Evolver's DIFFUSION mode, in one run.

    .venv/bin/python -m benchmarks.bench_diffusion [--dt 0.01]

Start: Evolver's own relaxed 100-bubble reference foam (exact arcs). Over a coarsening interval Δt short
enough for no topological change, von Neumann's law makes every area exactly linear in time,
A_i(Δt) = A_i(0) + (π/3) κ T (n_i − 6) Δt: the exact reference.

* mesofoam: targets advanced exactly, one Newton solve (what ``Coarsening`` does between events).
* Evolver: the same foam written by ``write_datafile`` with ``diffusion 1`` (κ = 1). Evolver moves volume
  scale·D·length·Δp per iteration; to be quasistatic each time step s is one diffusion iteration at fixed
  scale ``m s`` followed by a relaxation with diffusion off (``g 20`` and ``hessian_seek``), Δt/s times;
  areas read back. (Plain ``g Δt/s`` at fixed scale does not relax the foam between steps: measured,
  its error stays ~0.2 whatever the step.)

Reported: the largest relative area error against the exact law and the wall time, for Evolver at
several time steps and for mesofoam.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

REF = Path(__file__).resolve().parents[1] / "tests" / "data" / "evolver"


def exact_areas(foam, dt):
    from mesofoam.calibrate.foam.geometry import bubble_areas

    return bubble_areas(foam) + np.pi / 3 * (foam.sides() - 6) * dt


def mesofoam_interval(foam, dt):
    from mesofoam.calibrate.foam.equilibrium import solve
    from mesofoam.calibrate.foam.geometry import bubble_areas

    f = foam.copy()
    t = time.perf_counter()
    f.target_area = f.target_area + np.pi / 3 * (f.sides() - 6) * dt
    solve(f)
    return time.perf_counter() - t, bubble_areas(f)


def evolver_interval(foam, dt, step, workdir):
    from mesofoam.calibrate.foam.evolver_io import write_datafile

    exe = shutil.which("evolver-nox-d")
    path = write_datafile(foam, Path(workdir) / "diff.fe")
    text = path.read_text().replace("STRING\n", "STRING\ndiffusion 1\n", 1)
    path.write_text(text)
    n = int(round(dt / step))
    # quasistatic: each time step s is one diffusion iteration followed by a full relaxation
    cmds = ["quiet on", "diffusion off", "optimize 1", "g 100", "hessian_seek",
            f"stepk := {{ diffusion on; m {step:.12g}; g 1; diffusion off; optimize 1; g 20; hessian_seek; }}",
            f"for (kk := 1; kk <= {n}; kk += 1) stepk", "g 100", "hessian_seek", "quiet off",
            'foreach body bb do printf "BODY %d %.17g\\n", bb.original, bb.volume', "q", "q"]
    t = time.perf_counter()
    out = subprocess.run([exe, "-x", str(path)], input="\n".join(cmds) + "\n", capture_output=True,
                         text=True, timeout=3600).stdout
    wall = time.perf_counter() - t
    rows = [ln.split() for ln in out.splitlines() if re.match(r"^BODY \d+ ", ln)]
    ids = np.array([int(r[1]) for r in rows])
    vol = np.array([float(r[2]) for r in rows])
    order = np.argsort(ids)
    return wall, vol[order], ids[order]


def main(argv=None):
    from mesofoam.calibrate.foam.evolver_io import read_dump

    ap = argparse.ArgumentParser()
    ap.add_argument("--dt", type=float, default=0.01)
    a = ap.parse_args(argv)
    foam = read_dump(REF / "voronoi_N100_s424242.relaxed.dmp")
    from mesofoam.calibrate.foam.equilibrium import solve

    solve(foam)
    exact = exact_areas(foam, a.dt)
    tm, Am = mesofoam_interval(foam, a.dt)
    print(f"Δt = {a.dt} (κT = 1), N = {foam.n_bubbles}; area change up to {np.abs(exact - foam.target_area).max():.3g}")
    print(f"mesofoam: {tm * 1e3:.1f} ms, max relative area error {np.abs(Am / exact - 1).max():.2e}")
    if shutil.which("evolver-nox-d") is None:
        print("evolver-nox-d not installed: Evolver side skipped")
        return
    order = np.argsort(foam.bubble_id)
    with tempfile.TemporaryDirectory() as d:
        for step in (a.dt / 10, a.dt / 100, a.dt / 1000):
            te, Ae, ids = evolver_interval(foam, a.dt, step, d)
            rel = np.abs(Ae / exact[order] - 1)
            err = rel.max()
            k = int(np.argmax(rel))
            print(f"   worst bubble {ids[k]}: n = {foam.sides()[order][k]}, exact {exact[order][k]:.6f}, "
                  f"Evolver {Ae[k]:.6f}, start {foam.target_area[order][k]:.6f}; total area {Ae.sum():.10f}")
            print(f"Evolver DIFFUSION, time step {step:.1e} ({int(round(a.dt / step))} iterations): {te:.2f} s, "
                  f"max relative area error {err:.2e}; time ratio mesofoam/Evolver {tm / te:.2e}")


if __name__ == "__main__":
    main()
