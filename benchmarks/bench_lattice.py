"""Lattice benchmarks, side by side in one run, reported as rates and ratios (never timed unit tests).

    .venv/bin/python -m benchmarks.bench_lattice            # everything (~3 min on 2 cores)
    .venv/bin/python -m benchmarks.bench_lattice --quick    # smaller sizes (~40 s)

Prints Markdown tables (pasted into docs/benchmarks.md, section "Lattice"). Peak resident sizes are
measured in fresh subprocesses (``VmHWM`` of /proc/self/status; ``ru_maxrss`` would inherit the
parent's peak across fork + exec).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

from mesofoam.lattice import kernels as K
from mesofoam.lattice.effects import build_effects
from mesofoam.lattice.config import RunConfig
from mesofoam.lattice.engine import Engine
from mesofoam.lattice.fft import available, make_plan
from mesofoam.lattice.greens import fourier_kernel
from mesofoam.lattice.params import LatticeParams

PARAMS = dict(G=0.42, c=1.25, lambda_mean=0.3, chi=8.3, R=1.0, site_area=4.0)
MF = ["coarsening_events", "stress_bias", "mean_field"]
EL = ["coarsening_events", "stress_bias", "elastic_interactions"]
EL_ADD = ["coarsening_events", "stress_bias", "elastic_interactions_per_event_add"]  # slow exact references
EL_FFT = ["coarsening_events", "stress_bias", "elastic_interactions_per_event_fft"]


def engine(effects, L, n, options=None, sigma=0.02, seed=1, table=0, **p):
    params = LatticeParams(**{**PARAMS, **p})
    return Engine(RunConfig(L=L, n_events=n, sigma=sigma, seed=seed, event_table_every=table,
                            series_points=100), params, build_effects(effects, options or {}))


def rate(effects, L, n, options=None, **kw):
    """(events/s of run(), setup s, the Dataset)."""
    t0 = time.perf_counter()
    eng = engine(effects, L, n, options, **kw)
    t1 = time.perf_counter()
    ds = eng.run()
    t2 = time.perf_counter()
    return n / (t2 - t1), t1 - t0, ds, eng


def warm():
    for eff in (EL, EL_ADD, EL_FFT):
        engine(eff, 16, 300, table=1).run()
    engine(MF, 16, 1000, table=1).run()
    engine(EL, 16, 300, {"elastic_interactions": {"precision": "float32"}}).run()


def bench_interactions(L, n_fast, n_slow, repeats=3):
    """Fast update (flush every k) and both per-event full updates, interleaved ``repeats`` times so
    that a busy machine slows all of them alike; medians and the median of per-repeat ratios."""
    ks = (L, 2 * L, 4 * L)
    rates = {f"fast, flush every {k}": [] for k in ks}
    rates["fast, flush every 2L, float32"] = []
    rates["per-event O(N) kernel add"] = []
    rates["per-event FFT update"] = []
    ratios = []
    for _ in range(repeats):
        for k in ks:
            r, _, _, _ = rate(EL, L, n_fast, {"elastic_interactions": {"flush_every": k}})
            rates[f"fast, flush every {k}"].append(r)
        r32, _, _, _ = rate(EL, L, n_fast, {"elastic_interactions": {"precision": "float32"}})
        rates["fast, flush every 2L, float32"].append(r32)
        r_add, _, _, _ = rate(EL_ADD, L, n_slow)
        r_fft, _, _, _ = rate(EL_FFT, L, max(n_slow // 4, 20))
        rates["per-event O(N) kernel add"].append(r_add)
        rates["per-event FFT update"].append(r_fft)
        ratios.append(rates[f"fast, flush every {2 * L}"][-1] / max(r_add, r_fft))
    return rates, float(np.median(ratios)), ratios


def bench_mean_field(n):
    out = []
    for table in (0, 1000):
        r, _, _, _ = rate(MF, 1024, n, table=table)
        out.append((table, r))
    return out


def bench_sizes(sizes, events_per_L):
    out = []
    for L in sizes:
        n = max(8 * 2 * L, int(events_per_L * L * min(1.0, 256 / L)))  # >= 8 flushes
        r, setup, _, _ = rate(EL, L, n)
        out.append((L, n, r, setup))
    return out


def bench_flush(L, reps=10):
    """One flush (zero, scatter, 2 forward + 2 inverse real FFTs, kernel, add) per backend/threads/dtype."""
    out = []
    rng = np.random.default_rng(0)
    ix, iy = rng.integers(0, L, 2 * L), rng.integers(0, L, 2 * L)
    e = rng.normal(size=(2 * L, 2))
    for backend in available():
        for threads in ((1, 2) if backend == "pyfftw" else (1,)):
            for dtype in (np.float64, np.float32):
                p = make_plan(backend, 2, L, dtype, threads, "measure" if backend == "pyfftw" else "estimate")
                fk = fourier_kernel(L, 0.42, dtype=dtype, deviatoric_only=True)
                field = np.zeros((2, L, L), dtype)

                def flush():
                    p.real[...] = 0
                    K.scatter_add(ix, iy, e, p.real)
                    p.forward()
                    K.apply_kernel(p.spec, fk.m11, fk.m12, fk.m21, fk.m22)
                    p.inverse()
                    K.add_into(field, p.real)
                flush()
                t0 = time.perf_counter()
                for _ in range(reps):
                    flush()
                out.append((backend, threads, np.dtype(dtype).name, (time.perf_counter() - t0) / reps))
    return out


def bench_precision(L, n):
    r64, _, d64, e64 = rate(EL, L, n, table=1)
    r32, _, d32, e32 = rate(EL, L, n, {"elastic_interactions": {"precision": "float32"}}, table=1)
    same = np.flatnonzero(d64.alpha.values != d32.alpha.values)
    first = int(same[0]) if same.size else n
    upto = max(first, 1)
    ds = np.abs(d64.local_s2.values[:upto] - d32.local_s2.values[:upto]).max()
    scale = float(d64.local_s2.std())
    # field error after the same n events: flush the float64 run's events into a float32 field
    e = e64.p.eigenstrain(d64.strength.values)[:, None] * np.stack(
        [np.cos(2 * d64.alpha.values), np.sin(2 * d64.alpha.values)], axis=1)
    ix, iy = d64.event_x.values.astype(np.int64), d64.event_y.values.astype(np.int64)
    f = {}
    for prec in ("float64", "float32"):
        eng = engine(EL, L, 1, {"elastic_interactions": {"precision": prec}})
        for s in range(0, n, 2 * L):
            eng.model.flush(ix[s:s + 2 * L], iy[s:s + 2 * L], e[s:s + 2 * L])
        f[prec] = eng.model.field.astype(np.float64)
    ferr = np.abs(f["float64"] - f["float32"]).max() / np.abs(f["float64"]).max()
    return dict(r64=r64, r32=r32, first_divergence=first, max_local_err=ds, local_scale=scale,
                field_rel_err=ferr, n=n)


MEM_SNIPPET = """
import sys, json
from benchmarks.bench_lattice import engine, EL, MF
kind, L, n, table = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
import time
t0 = time.perf_counter()
eng = engine(MF if kind == 'mf' else EL, L, n, table=table)
eng.run()
hwm = [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM')][0]
print(json.dumps({'maxrss_kB': hwm, 'wall': time.perf_counter() - t0}))
"""


def peak_rss(kind, L, n, table=0):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", MEM_SNIPPET, kind, str(L), str(n), str(table)],
                         capture_output=True, text=True, cwd=root, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def baseline_rss():
    out = subprocess.run([sys.executable, "-c", "import mesofoam.lattice.engine, xarray;"
                          "print([l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')][0])"],
                         capture_output=True, text=True, check=True)
    return int(out.stdout.strip())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes and counts")
    args = ap.parse_args(argv)
    q = args.quick
    print(f"# lattice benchmarks: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}; "
          f"load average at start {os.getloadavg()[0]:.2f}\n")
    warm()

    L = 1024
    rates, ratio, ratios = bench_interactions(L, 30_000 if q else 150_000, 60 if q else 200,
                                              repeats=2 if q else 3)
    print(f"## L = {L} with interactions (both stress components, float64, pyFFTW 1 thread, MEASURE plans)\n")
    print("| update | events/s (median) | all repeats |\n| --- | ---: | --- |")
    for name, rs in rates.items():
        print(f"| {name} | {np.median(rs):.3g} | {', '.join(f'{r:.3g}' for r in rs)} |")
    print(f"\nfast (default flush 2L) / the faster per-event full update, per repeat: "
          f"{', '.join(f'{r:.0f}×' for r in ratios)}; median **{ratio:.0f}×**\n")

    mf = bench_mean_field(2_000_000 if q else 20_000_000)
    print("## Mean field (L = 1024)\n\n| event table | events/s |\n| --- | ---: |")
    for table, r in mf:
        print(f"| {'none' if table == 0 else f'every {table}th'} | {r:.3g} |")

    sizes = (64, 256, 1024) if q else (64, 128, 256, 512, 1024, 2048, 4096)
    sz = bench_sizes(sizes, 100 if q else 400)
    print("\n## Cost per event against L (fast update, flush every 2L)\n")
    print("| L | events | events/s | µs/event | setup s | µs/event / √(N log N) ×1e3 |\n| ---: | ---: | ---: | ---: | ---: | ---: |")
    for L_, n, r, setup in sz:
        N = L_ * L_
        print(f"| {L_} | {n} | {r:.3g} | {1e6 / r:.2f} | {setup:.2f} | {1e9 / r / np.sqrt(N * np.log(N)):.3f} |")

    fl = bench_flush(1024)
    print("\n## One flush at L = 1024 (2 forward + 2 inverse real FFTs, kernel product, field add)\n")
    print("| backend | threads | precision | ms |\n| --- | ---: | --- | ---: |")
    for b, t, d, s in fl:
        print(f"| {b} | {t} | {d} | {1e3 * s:.2f} |")

    pr = bench_precision(256, 20_000 if q else 100_000)
    print(f"\n## float32 against float64 (L = 256, {pr['n']} events, same seed)\n")
    print(f"- events/s: float64 {pr['r64']:.3g}, float32 {pr['r32']:.3g} (ratio {pr['r32'] / pr['r64']:.2f})")
    print(f"- identical orientations for the first {pr['first_divergence']} events; up to there the "
          f"largest local-stress difference is {pr['max_local_err']:.2e} (local stress sd {pr['local_scale']:.3g})")
    print(f"- field after the same {pr['n']} events: max relative error {pr['field_rel_err']:.2e}")

    print(f"\nload average after the timings: {os.getloadavg()[0]:.2f}")
    base = baseline_rss()
    print(f"\n## Peak resident size (fresh process; imports alone {base / 1024:.0f} MiB)\n")
    print("| run | L | events | peak RSS MiB | wall s |\n| --- | ---: | ---: | ---: | ---: |")
    mem = [("mean field", "mf", 4096, 1_000_000, 0), ("mean field", "mf", 4096, 10_000_000, 0),
           ("mean field, table every 1000th", "mf", 4096, 10_000_000, 1000),
           ("interactions", "el", 1024, 20_000, 0)]
    if not q:
        mem.append(("interactions", "el", 4096, 20_000, 0))
    for name, kind, L_, n, table in mem:
        m = peak_rss(kind, L_, n, table)
        print(f"| {name} | {L_} | {n} | {m['maxrss_kB'] / 1024:.0f} | {m['wall']:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
