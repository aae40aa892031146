"""Creep / coarsening speed: T1s per second of wall time and peak memory against N.

    .venv/bin/python -m benchmarks.bench_creep [--sizes 100,200,400,1000] [--until-fraction 0.5]
    .venv/bin/python -m benchmarks.bench_creep --sizes 400,1000,2000,5000,10000 --t1-events 30

Each N runs in a fresh subprocess (ru_maxrss is per process): a relaxed Voronoi-area foam (the paper's
polydisperse Voronoi start) is loaded to σ = 0 at imposed stress and coarsened until ``until_fraction``
of its bubbles remain. Reported: wall time of the coarsening (not the initial relaxation), T1s, T2s,
steps, T1s per second and peak resident memory. Evolver's DIFFUSION mode is not compared (see
docs/benchmarks.md).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time


def one(n: int, until_fraction: float, seed: int, t1_events: int = 0) -> dict:
    import resource

    from calibrate.foam.coarsen import Coarsening
    from calibrate.foam.generate import voronoi_foam
    from calibrate.foam.relax import relax

    f = voronoi_foam(n, seed, areas="voronoi")
    relax(f, tol=1e-11)
    c = Coarsening(f, mode="stress", sigma=0.0).start()
    t = time.perf_counter()
    if t1_events:  # a fixed number of T1s instead of a fraction of the bubbles (large N)
        while len(c.t1s) < t1_events:
            c.advance()
    else:
        c.run(max(3, int(round(until_fraction * n))))
    wall = time.perf_counter() - t
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return dict(n=n, wall=wall, t1=len(c.t1s), t2=len(c.t2s), steps=c.steps, t1_per_s=len(c.t1s) / wall,
                events_per_s=(len(c.t1s) + len(c.t2s)) / wall, peak_rss_mib=rss)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="100,200,400")
    ap.add_argument("--until-fraction", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--t1-events", type=int, default=0, help="stop after this many T1s (0: use --until-fraction)")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(a.one, a.until_fraction, a.seed, a.t1_events)))
        return 0
    print("| N | coarsening wall time | T1s | T2s | steps | T1s per s | events per s | peak RSS |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for n in (int(x) for x in a.sizes.split(",")):
        p = subprocess.run([sys.executable, "-m", "benchmarks.bench_creep", "--one", str(n), "--until-fraction",
                            str(a.until_fraction), "--seed", str(a.seed), "--t1-events", str(a.t1_events)],
                           capture_output=True, text=True)
        if p.returncode:
            print(f"| {n} | failed: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode} |")
            continue
        r = json.loads(p.stdout)
        print(f"| {n} | {r['wall']:.1f} s | {r['t1']} | {r['t2']} | {r['steps']} | {r['t1_per_s']:.1f} | "
              f"{r['events_per_s']:.1f} | {r['peak_rss_mib']:.0f} MiB |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
