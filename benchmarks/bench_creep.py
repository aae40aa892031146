"""Creep / coarsening speed: T1s per second of wall time and peak memory against N, Newton–Krylov against
a fresh factorisation per Newton step (the baseline), side by side from the same start.

    .venv/bin/python -m benchmarks.bench_creep [--sizes 100,200,400] [--until-fraction 0.5]
    .venv/bin/python -m benchmarks.bench_creep --sizes 400,1000,2000,5000,10000 --t1-events 30

Each N runs in a fresh subprocess (ru_maxrss is per process): a relaxed Voronoi-area foam (the paper's
polydisperse Voronoi start) is loaded to σ = 0 at imposed stress, then coarsened — once with
Newton–Krylov (``linsolve.KRYLOV = True``, the default), once with a fresh sparse factorisation for every
Newton step and linear response (``--baseline``; ``--no-baseline`` skips it) — until ``until_fraction``
of its bubbles remain or ``--t1-events`` T1s happened. Both runs are checked to be the same run (event
times and strain to 1e-8). Reported: wall time of the coarsening (not the initial relaxation), T1s, T2s,
steps, factorisations, T1s per second, the ratio of wall times, the linear solver (SuperLU or MKL
PARDISO, `pip install -e .[fast]`) and the peak resident memory after the start and the Newton–Krylov
run, and of the whole process (which also holds the baseline's copy).
"""
from __future__ import annotations

import argparse
import copy
import json
import subprocess
import sys
import time


def _coarsen(c0, until_fraction, t1_events, krylov):
    from mesofoam.calibrate.foam import linsolve

    linsolve.KRYLOV = krylov
    c = copy.deepcopy(c0)
    calls = {"n": 0}
    real = linsolve.factorize

    def counting(A):
        calls["n"] += 1
        return real(A)

    linsolve.factorize = counting
    n = c.foam.n_bubbles
    t = time.perf_counter()
    try:
        if t1_events:  # a fixed number of T1s instead of a fraction of the bubbles (large N)
            while len(c.t1s) < t1_events:
                c.advance()
        else:
            c.run(max(3, int(round(until_fraction * n))))
    finally:
        linsolve.factorize = real
        linsolve.KRYLOV = True
    wall = time.perf_counter() - t
    return c, dict(wall=wall, t1=len(c.t1s), t2=len(c.t2s), steps=c.steps, factorisations=calls["n"],
                   t1_per_s=len(c.t1s) / wall, events_per_s=(len(c.t1s) + len(c.t2s)) / wall)


def one(n: int, until_fraction: float, seed: int, t1_events: int = 0, baseline: bool = True) -> dict:
    import resource

    from mesofoam.calibrate.foam import linsolve  # first: the package sets one BLAS thread before numpy loads

    import numpy as np

    from mesofoam.calibrate.foam.coarsen import Coarsening
    from mesofoam.calibrate.foam.generate import voronoi_foam
    from mesofoam.calibrate.foam.relax import relax

    f = voronoi_foam(n, seed, areas="voronoi")
    t = time.perf_counter()
    relax(f, tol=1e-11)
    c0 = Coarsening(f, mode="stress", sigma=0.0).start()
    start = time.perf_counter() - t
    c0.lin.anchor = None  # both runs start without a factorisation in hand
    unknowns = 2 * f.n_vertices + f.n_bubbles - 2
    solver = "PARDISO" if (linsolve._pypardiso is not None and unknowns >= linsolve.PARDISO_MIN_SIZE) else \
        f"SuperLU {linsolve._order(unknowns)}"
    ck, rk = _coarsen(c0, until_fraction, t1_events, True)
    out = dict(n=n, start=start, solver=solver, krylov=rk,
               peak_rss_krylov_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    if baseline:
        cf, rf = _coarsen(c0, until_fraction, t1_events, False)
        same = (len(ck.t1s) == len(cf.t1s) and abs(ck.time - cf.time) <= 1e-8 * max(ck.time, 1e-300)
                and abs(ck.strain - cf.strain) <= 1e-8
                and np.allclose([r.time for r in ck.t1s], [r.time for r in cf.t1s], rtol=1e-8, atol=0))
        out.update(fresh=rf, same_run=bool(same), speedup=rf["wall"] / rk["wall"])
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="100,200,400")
    ap.add_argument("--until-fraction", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--t1-events", type=int, default=0, help="stop after this many T1s (0: use --until-fraction)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the fresh-factorisation baseline")
    ap.add_argument("--json", help="also write the results to this JSON file")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(a.one, a.until_fraction, a.seed, a.t1_events, not a.no_baseline)))
        return 0
    print("| N | solver | start | wall (Newton–Krylov) | T1s | T2s | steps | factorisations | T1s per s "
          "| wall (fresh LU) | factorisations | speed-up | same run | peak RSS (start + Newton–Krylov run / process) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for n in (int(x) for x in a.sizes.split(",")):
        cmd = [sys.executable, "-m", "benchmarks.bench_creep", "--one", str(n), "--until-fraction",
               str(a.until_fraction), "--seed", str(a.seed), "--t1-events", str(a.t1_events)]
        if a.no_baseline:
            cmd.append("--no-baseline")
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode:
            print(f"| {n} | failed: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode} |")
            continue
        r = json.loads(p.stdout)
        rows.append(r)
        k = r["krylov"]
        base = (f"{r['fresh']['wall']:.1f} s | {r['fresh']['factorisations']} | {r['speedup']:.2f}× | "
                f"{'yes' if r['same_run'] else 'NO'}") if "fresh" in r else "– | – | – | –"
        print(f"| {n} | {r['solver']} | {r['start']:.0f} s | {k['wall']:.1f} s | {k['t1']} | {k['t2']} | {k['steps']} | "
              f"{k['factorisations']} | {k['t1_per_s']:.2f} | {base} | {r['peak_rss_krylov_mib']:.0f} / "
              f"{r['peak_rss_mib']:.0f} MiB |", flush=True)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
