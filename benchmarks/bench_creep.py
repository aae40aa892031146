"""Creep / coarsening speed: T1s per second of wall time and peak memory against N, the fast solver against
the baseline (the algorithm before issue #12), side by side from the same start.

    .venv/bin/python -m benchmarks.bench_creep [--sizes 100,200,400] [--until-fraction 0.5]
    .venv/bin/python -m benchmarks.bench_creep --sizes 400,1000,2000,5000,10000 --t1-events 30

Each N runs in a fresh subprocess (ru_maxrss is per process): a relaxed Voronoi-area foam (the paper's
polydisperse Voronoi start) is loaded to σ = 0 at imposed stress, then coarsened — once with the
default solver (``CoarseningParams.solver = "fast"``), once with ``solver = "baseline"`` (numpy assembly,
Newton–Krylov as before issue #12; ``--no-baseline`` skips it) — until ``until_fraction`` of its bubbles
remain or ``--t1-events`` T1s happened. Both runs are checked to be the same run (the same T1s and T2s,
event times and the strain after every instant to 1e-8; ``same_run``), and whether their sequences of steps
and events are the same too (the table says where two T1s of one instant were made as one event in one run
and as two in the other). With ``--repeat k`` each solver runs k
times, interleaved (fast, baseline, baseline, fast, ...): walls are medians, the speed-up is the median of
the k pairs' ratios (on a shared machine the load changes between runs); the process CPU time of each
run (``time.process_time``) is reported beside the wall time, with the median ratio of its pairs (less
sensitive to the other processes on a loaded machine). ``--follow-t1`` measures the solver
``"follow_t1"`` in place of ``"fast"`` (the anchor updated to each T1 by a low-rank correction, ``linsolve.follow``). ``--only fast|baseline`` runs one solver
alone in each process, from its own start (its peak memory: the baseline path does not load numba).
``--tols 1e-10,1e-9`` also runs the measured solver with these equilibrium tolerances (``CoarseningParams.tol``;
the runs' own is 1e-11) from the same start, once each, against the baseline at 1e-11 (its median time): what
the accuracy of every equilibrium costs in time, and how far the run moves (the same-run check). Reported: wall time of the coarsening
(not the initial relaxation), T1s, T2s, steps, factorisations, T1s per second, the ratio of wall times,
the linear solver (the fast solvers: LDLᵀ by supernodes in AMD's ordering; the baseline: SuperLU or MKL PARDISO, `pip install -e .[fast]`) and the peak resident memory after
the start and the fast run, and of the whole process (which also holds the baseline's copy).
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import subprocess
import sys
import time


def _coarsen(c0, until_fraction, t1_events, solver, tol=None):
    from mesofoam.calibrate.foam import linsolve

    c = copy.deepcopy(c0)
    c.params = dataclasses.replace(c.params, solver=solver, **({} if tol is None else {"tol": tol}))
    c.lin.invalidate()
    calls = {"n": 0}
    real = linsolve.factorize

    def counting(A, border=None, *args):
        calls["n"] += 1
        return real(A, border, *args)

    linsolve.factorize = counting
    n = c.foam.n_bubbles
    kinds = []
    t, cpu = time.perf_counter(), time.process_time()
    try:
        if t1_events:  # a fixed number of T1s instead of a fraction of the bubbles (large N)
            while len(c.t1s) < t1_events:
                kinds.append(c.advance())
        else:
            until = max(3, int(round(until_fraction * n)))
            while c.foam.n_bubbles > until:
                kinds.append(c.advance())
    finally:
        linsolve.factorize = real
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    c.kinds = kinds
    return c, dict(wall=wall, cpu=cpu, t1=len(c.t1s), t2=len(c.t2s), steps=c.steps, factorisations=calls["n"],
                   t1_per_s=len(c.t1s) / wall, events_per_s=(len(c.t1s) + len(c.t2s)) / wall)


def same_run(a, b, tol: float = 1e-8) -> dict:
    """Whether two runs from one start are the same run: the same T1s (bubbles) and T2s (bubble) at the
    same times (as sets at each instant), and the same strain after each instant of the run (the last point at each time: steps
    and events), times relative, within ``tol``. ``same_events``: also the same sequence of steps and
    events, and of the T1s within each instant. Two T1s due at one instant can be made as one event (the
    second inside the relaxation after the first) or as two, and cascade T1s found in another order; which
    depends on the solver's iterates, so round-off can flip it (docs/benchmarks.md, issue #12, sixth and
    seventh rounds): the foam, the strain and the T1s are the same either way, only the split of that
    instant's strain jump between its T1 records differs."""
    import numpy as np

    def instants(c):
        last = {}
        for p in c.series:
            last[p.time] = p.strain  # dicts keep the order of the first point at each time
        return np.array(list(last)), np.array(list(last.values()))

    def by_instant(records, key):
        at = {}
        for r in records:
            at.setdefault(r.time, []).append(key(r))
        return np.array(list(at)), [sorted(v) for v in at.values()]

    (ta, ga), (tb, gb) = instants(a), instants(b)
    (t1a, ia), (t1b, ib) = (by_instant(c.t1s, lambda r: tuple(r.bubble_ids)) for c in (a, b))
    (t2a, ja), (t2b, jb) = (by_instant(c.t2s, lambda r: r.bubble_id) for c in (a, b))
    seq = ia == ib and ja == jb and len(ta) == len(tb)
    scale = max(ta.max(), 1e-300) if len(ta) else 1.0
    dt = float(max(np.abs(x - y).max(initial=0.0) for x, y in ((ta, tb), (t1a, t1b), (t2a, t2b))) / scale) \
        if seq else float("inf")
    dg = float(np.abs(ga - gb).max(initial=0.0)) if seq else float("inf")
    same_events = a.kinds == b.kinds and [r.bubble_ids for r in a.t1s] == [r.bubble_ids for r in b.t1s]
    return dict(same_run=bool(seq and dt <= tol and dg <= tol), max_time_diff=dt, max_strain_diff=dg,
                same_events=same_events)


def one(n: int, until_fraction: float, seed: int, t1_events: int = 0, baseline: bool = True,
        repeat: int = 1, only: str | None = None, follow_t1: bool = False, tols=()) -> dict:
    import resource

    fast = "follow_t1" if follow_t1 else "fast"  # the solver measured against the baseline

    from mesofoam.calibrate.foam import linsolve  # first: the package sets one BLAS thread before numpy loads
    from mesofoam.calibrate.foam.coarsen import Coarsening
    from mesofoam.calibrate.foam.generate import voronoi_foam
    from mesofoam.calibrate.foam.relax import relax
    import numpy as np

    f = voronoi_foam(n, seed, areas="voronoi")
    t = time.perf_counter()
    relax(f, tol=1e-11)
    c0 = Coarsening(f, mode="stress", sigma=0.0, solver=only or "fast").start()
    start = time.perf_counter() - t
    c0.lin.anchor = None  # both runs start without a factorisation in hand
    unknowns = 2 * f.n_vertices + f.n_bubbles - 2
    general = "PARDISO" if (linsolve._pypardiso is not None and unknowns >= linsolve.PARDISO_MIN_SIZE) else \
        f"SuperLU {linsolve._order(unknowns)}"
    # the fast solvers factorise by bordered LDLᵀ, by supernodes (calibrate/foam/ldl.py, supernodal.py), the
    # baseline as before
    solver = f"fast: supernodal LDLᵀ (AMD); baseline: {general}"
    if only:  # one solver alone in the process (its peak memory)
        _, r1 = _coarsen(c0, until_fraction, t1_events, only)
        return dict(n=n, start=start, solver=solver, only=only, fast=r1,
                    peak_rss_fast_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                    peak_rss_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    ck, rk = _coarsen(c0, until_fraction, t1_events, fast)
    out = dict(n=n, start=start, solver=solver, fast=rk,
               peak_rss_fast_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    if baseline:
        # interleaved repeats (fast, baseline, baseline, fast, ...): on a shared machine the ratio of each
        # pair is taken, and the median reported
        walls = {"fast": [rk["wall"]], "baseline": []}
        cpus = {"fast": [rk["cpu"]], "baseline": []}
        cb, rb = _coarsen(c0, until_fraction, t1_events, "baseline")
        walls["baseline"].append(rb["wall"])
        cpus["baseline"].append(rb["cpu"])
        for r in range(1, repeat):
            for s in (("baseline", "fast") if r % 2 else ("fast", "baseline")):
                m = _coarsen(c0, until_fraction, t1_events, fast if s == "fast" else s)[1]
                walls[s].append(m["wall"])
                cpus[s].append(m["cpu"])
        ratios = sorted(b / f for b, f in zip(walls["baseline"], walls["fast"]))
        cpu_ratios = sorted(b / f for b, f in zip(cpus["baseline"], cpus["fast"]))
        for r_, s in ((rk, "fast"), (rb, "baseline")):
            r_["wall"] = float(np.median(walls[s]))
            r_["cpu"] = float(np.median(cpus[s]))
            r_["t1_per_s"] = r_["t1"] / r_["wall"]
        out.update(baseline=rb, speedup=float(np.median(ratios)), ratios=ratios, walls=walls,
                   cpu_speedup=float(np.median(cpu_ratios)), cpu_ratios=cpu_ratios, cpus=cpus,
                   **same_run(ck, cb))
        out["tols"] = []
        for tol in tols:  # the measured solver at other equilibrium tolerances (once each), against the baseline
            ct, rt = _coarsen(c0, until_fraction, t1_events, fast, tol)
            out["tols"].append(dict(tol=tol, solver=fast, wall=rt["wall"], cpu=rt["cpu"], speedup=rb["wall"] / rt["wall"],
                                    cpu_speedup=rb["cpu"] / rt["cpu"], **same_run(ct, cb)))
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="100,200,400")
    ap.add_argument("--until-fraction", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--t1-events", type=int, default=0, help="stop after this many T1s (0: use --until-fraction)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the baseline (solver 'baseline')")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each solver, interleaved; the speed-up is the median of the pairs' ratios")
    ap.add_argument("--only", choices=("fast", "baseline"),
                    help="run this solver alone (from its own start: its peak memory); no comparison")
    ap.add_argument("--follow-t1", action="store_true",
                    help="measure solver follow_t1 in place of fast (the low-rank updated anchor in T1 relaxations)")
    ap.add_argument("--tols", default="", help="also run the measured solver at these equilibrium tolerances "
                    "(comma-separated; the runs' own is 1e-11), once each, against the baseline")
    ap.add_argument("--json", help="also write the results to this JSON file")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    try:
        tols = [float(x) for x in a.tols.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--tols must be comma-separated numbers in (0, 1), got {a.tols!r}")
    if tols and (a.no_baseline or a.only):
        ap.error("--tols compares with the baseline: not with --no-baseline or --only")
    if any(not (0 < t < 1) for t in tols):
        ap.error(f"--tols must be numbers in (0, 1), got {a.tols!r}")
    if a.one:
        print(json.dumps(one(a.one, a.until_fraction, a.seed, a.t1_events, not a.no_baseline, a.repeat, a.only,
                             a.follow_t1, tols)))
        return 0
    print("| N | linear solver | start | wall (fast) | CPU (fast) | T1s | T2s | steps | factorisations | T1s per s "
          "| wall (baseline) | CPU (baseline) | factorisations | speed-up wall (pairs) | speed-up CPU (pairs) "
          "| same run (max time / strain diff) | peak RSS (start + fast run / process) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for n in (int(x) for x in a.sizes.split(",")):
        cmd = [sys.executable, "-m", "benchmarks.bench_creep", "--one", str(n), "--until-fraction",
               str(a.until_fraction), "--seed", str(a.seed), "--t1-events", str(a.t1_events), "--repeat",
               str(a.repeat)]
        if a.no_baseline:
            cmd.append("--no-baseline")
        if a.only:
            cmd += ["--only", a.only]
        if a.follow_t1:
            cmd.append("--follow-t1")
        if tols:
            cmd += ["--tols", a.tols]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode:
            print(f"| {n} | failed: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode} |")
            continue
        r = json.loads(p.stdout)
        rows.append(r)
        k = r["fast"]
        each = ", ".join(f"{x:.2f}" for x in r["ratios"]) if "ratios" in r else ""
        each_cpu = ", ".join(f"{x:.2f}" for x in r["cpu_ratios"]) if "cpu_ratios" in r else ""
        base = (f"{r['baseline']['wall']:.1f} s | {r['baseline']['cpu']:.1f} s | {r['baseline']['factorisations']} | "
                f"{r['speedup']:.2f}× ({each}) | {r['cpu_speedup']:.2f}× ({each_cpu}) | "
                f"{'yes' if r['same_run'] else 'NO'} ({r['max_time_diff']:.0e} / {r['max_strain_diff']:.0e})"
                f"{'' if r['same_events'] else ', events split otherwise'}"
                ) if "baseline" in r else "– | – | – | – | – | –"
        print(f"| {n} | {r['solver']} | {r['start']:.0f} s | {k['wall']:.1f} s | {k['cpu']:.1f} s | {k['t1']} | {k['t2']} | "
              f"{k['steps']} | "
              f"{k['factorisations']} | {k['t1_per_s']:.2f} | {base} | {r['peak_rss_fast_mib']:.0f} / "
              f"{r['peak_rss_mib']:.0f} MiB |", flush=True)
        for t in r.get("tols", []):
            print(f"| {n} | {t['solver']}, tol {t['tol']:.0e} | | {t['wall']:.1f} s | {t['cpu']:.1f} s | | | | | | | | | "
                  f"{t['speedup']:.2f}× | {t['cpu_speedup']:.2f}× | {'yes' if t['same_run'] else 'NO'} "
                  f"({t['max_time_diff']:.0e} / {t['max_strain_diff']:.0e}{'' if t['same_events'] else ', events split otherwise'}) | |",
                  flush=True)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
