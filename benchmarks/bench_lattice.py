"""Lattice benchmarks, side by side in one run, reported as rates and ratios (never timed unit tests).

    .venv/bin/python -m benchmarks.bench_lattice            # everything (~15 min on 2 cores)
    .venv/bin/python -m benchmarks.bench_lattice --quick    # smaller sizes (~2 min)
    .venv/bin/python -m benchmarks.bench_lattice --only scaling --sizes 64,1024 --repeats 3

The pending-event look-ups are measured against the baseline, today's scheme (``BASELINE``: flush
every 2L, every pair looked up in event order in the full table, ``kernels.event_order_block``, FFTW's
estimated plans), in the same run, interleaved repeat by repeat.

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

BASELINE = "today's look-ups (flush 2L, event order, full table, FFTW estimate)"
NEW = "the default (certified through a bounded table from L = 512, kernels.certified_block), shipped FFTW plans"

PARAMS = dict(G=0.42, c=1.25, lambda_mean=0.3, chi=8.3, R=1.0, site_area=4.0)
MF = ["coarsening_events", "stress_bias", "mean_field"]
EL = ["coarsening_events", "stress_bias", "elastic_interactions"]
EL_ADD = ["coarsening_events", "stress_bias", "elastic_interactions_per_event_add"]  # slow exact references
EL_FFT = ["coarsening_events", "stress_bias", "elastic_interactions_per_event_fft"]


def engine(effects, L, n, options=None, sigma=0.02, seed=1, table=0, **p):
    params = LatticeParams(**{**PARAMS, **p})
    return Engine(RunConfig(L=L, n_events=n, sigma=sigma, seed=seed, event_table_every=table,
                            series_points=100), params, build_effects(effects, options or {}))


def use_baseline(model):
    """Today's look-up scheme on this ElasticModel: every pending pair looked up in event order in the
    full (L, L, 4) table (kernels.event_order_block)."""
    def process(ev, rule, smean, decay, out_e, out_s, out_sign):
        K.event_order_block(ev.ix, ev.iy, ev.a0, ev.u, ev.amp, model.field, model.table, rule,
                            smean, decay, out_e, out_s, out_sign)
    model.process = process


def rate(effects, L, n, options=None, baseline=False, **kw):
    """(events/s of run(), setup s, the Dataset, the Engine); ``baseline``: today's look-up scheme.
    The Engine's ``cpu_per_event`` is the process CPU time of run() per event (less sensitive to other
    sessions on the machine than the wall time)."""
    t0 = time.perf_counter()
    if baseline:  # flushing every 2L with FFTW's estimated plans (before the shipped wisdom)
        options = {**(options or {}), "elastic_interactions": {"flush_every": 2 * L, "fft_effort": "estimate"}}
    eng = engine(effects, L, n, options, **kw)
    if baseline:
        use_baseline(eng.model)
    t1, c1 = time.perf_counter(), time.process_time()
    ds = eng.run()
    t2, c2 = time.perf_counter(), time.process_time()
    eng.cpu_per_event = (c2 - c1) / n
    return n / (t2 - t1), t1 - t0, ds, eng


def warm():
    for eff in (EL, EL_ADD, EL_FFT):
        engine(eff, 16, 300, table=1).run()
    engine(MF, 16, 1000, table=1).run()
    engine(EL, 16, 300, {"elastic_interactions": {"precision": "float32"}}).run()


def bench_interactions(L, n_fast, n_slow, repeats=3):
    """The baseline, the new default and its neighbours in flush interval, float32, and both per-event
    full updates, interleaved ``repeats`` times so that a busy machine slows all of them alike;
    medians, and the medians of the per-repeat ratios new / baseline and new / per-event."""
    flush = K.blocking(L)[0]
    fast = {BASELINE: dict(baseline=True), f"{NEW}: flush every {flush}": {}}
    for k in (2 * L, 4 * L, 16 * L):
        if k != flush:
            fast[f"{NEW}, flush every {k}"] = {"options": {"elastic_interactions": {"flush_every": k}}}
    fast[f"{NEW}, float32"] = {"options": {"elastic_interactions": {"precision": "float32"}}}
    rates = {name: [] for name in fast}
    rates["per-event O(N) kernel add"] = []
    rates["per-event FFT update"] = []
    cpu = {name: [] for name in fast}
    vs_base, vs_slow, cpu_vs_base = [], [], []
    for _ in range(repeats):
        for name, kw in fast.items():
            r, _, _, eng = rate(EL, L, n_fast, **kw)
            rates[name].append(r)
            cpu[name].append(eng.cpu_per_event)
        r_add, _, _, _ = rate(EL_ADD, L, n_slow)
        r_fft, _, _, _ = rate(EL_FFT, L, max(n_slow // 4, 20))
        rates["per-event O(N) kernel add"].append(r_add)
        rates["per-event FFT update"].append(r_fft)
        new = rates[f"{NEW}: flush every {flush}"][-1]
        vs_base.append(new / rates[BASELINE][-1])
        vs_slow.append(new / max(r_add, r_fft))
        cpu_vs_base.append(cpu[BASELINE][-1] / cpu[f"{NEW}: flush every {flush}"][-1])
    return rates, cpu, vs_base, vs_slow, cpu_vs_base


def bench_mean_field(n):
    out = []
    for table in (0, 1000):
        r, _, _, _ = rate(MF, 1024, n, table=table)
        out.append((table, r))
    return out


def bench_scaling(sizes, repeats, events=204_800):
    """Per L: the baseline and the new default, interleaved ``repeats`` times; each run draws a whole
    number (>= 4, so that the first touch of the field's pages weighs little) of the new scheme's flush
    intervals (3L, 4L up to L = 64), about
    ``events`` × min(1, 512/L)."""
    out = []
    for L in sizes:
        flush = K.blocking(L)[0]
        n = flush * max(4, round(events * min(1.0, 512 / L) / flush))
        runs = {BASELINE: [], NEW: []}
        cpu = {BASELINE: [], NEW: []}
        setup = []
        for _ in range(repeats):
            for name in runs:
                r, st, _, eng = rate(EL, L, n, baseline=name == BASELINE)
                runs[name].append(r)
                cpu[name].append(eng.cpu_per_event)
                setup.append(st)
        speedup = [b / a for a, b in zip(runs[BASELINE], runs[NEW])]
        how = "certified" if K.certified(L) else (f"sub-blocks of {K.blocking(L)[1]}" if K.blocking(L)[1] else "—")
        out.append(dict(L=L, n=n, flush=flush, how=how, runs=runs, setup=float(np.median(setup)),
                        cpu={k: float(np.median(v)) for k, v in cpu.items()},
                        speedup=float(np.median(speedup)), speedups=speedup, load=os.getloadavg()[0]))
    return out


def scaling_table(rows):
    """Markdown: events/s and µs per event of both schemes, and µs/event / √(N log N) normalised to
    its value at L = 64 and at L = 128 (1 = the cost grows as √(N log N) from there)."""
    per = {name: {r["L"]: 1e6 / np.median(r["runs"][name]) for r in rows} for name in (BASELINE, NEW)}
    unit = {name: {L: c / np.sqrt(L * L * np.log(L * L)) for L, c in per[name].items()} for name in per}
    lines = ["| L | events | flush every | pending sums | baseline events/s | new events/s | baseline µs/event | "
             "new µs/event | new / baseline (median of repeats) | new ÷ √(N log N), ×(L=64) | ×(L=128) | "
             "baseline ×(L=64) | CPU µs/event baseline, new | load |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        L = r["L"]
        norm = [unit[NEW][L] / unit[NEW][L0] if L0 in unit[NEW] else float("nan") for L0 in (64, 128)]
        bnorm = unit[BASELINE][L] / unit[BASELINE][64] if 64 in unit[BASELINE] else float("nan")
        lines.append(f"| {L} | {r['n']} | {r['flush']} | {r['how']} | "
                     f"{np.median(r['runs'][BASELINE]):.3g} | {np.median(r['runs'][NEW]):.3g} | "
                     f"{per[BASELINE][L]:.3g} | {per[NEW][L]:.3g} | **{r['speedup']:.2f}×** "
                     f"({', '.join(f'{x:.2f}' for x in r['speedups'])}) | {norm[0]:.2f} | {norm[1]:.2f} | "
                     f"{bnorm:.2f} | {1e6 * r['cpu'][BASELINE]:.3g}, {1e6 * r['cpu'][NEW]:.3g} | {r['load']:.1f} |")
    return "\n".join(lines)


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
    flush = K.blocking(L)[0]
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
        for s in range(0, n, flush):
            eng.model.flush(ix[s:s + flush], iy[s:s + flush], e[s:s + flush])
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


SECTIONS = ("interactions", "mean_field", "scaling", "flush", "precision", "memory")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes and counts")
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"comma-separated sections of {SECTIONS}")
    ap.add_argument("--sizes", default="", help="L values of the scaling section (default 64 ... 4096)")
    ap.add_argument("--repeats", type=int, default=0, help="interleaved repeats (default 3, quick 2)")
    args = ap.parse_args(argv)
    q = args.quick
    only = set(args.only.split(","))
    reps = args.repeats or (2 if q else 3)
    print(f"# lattice benchmarks: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}; "
          f"load average at start {os.getloadavg()[0]:.2f}\n")
    warm()

    if "interactions" in only:
        L = 1024
        rates, cpu, vs_base, vs_slow, cpu_vs_base = bench_interactions(L, 32_768 if q else 131_072,
                                                                       60 if q else 200, reps)
        print(f"## L = {L} with interactions (both stress components, float64 unless said, pyFFTW 1 thread, "
              "the scenes' default FFTW planning)\n")
        print("| update | events/s (median) | all repeats | CPU µs/event (median) |\n| --- | ---: | --- | ---: |")
        for name, rs in rates.items():
            c = f"{1e6 * np.median(cpu[name]):.3g}" if name in cpu else ""
            print(f"| {name} | {np.median(rs):.3g} | {', '.join(f'{r:.3g}' for r in rs)} | {c} |")
        print(f"\nnew default / baseline, per repeat: {', '.join(f'{r:.2f}×' for r in vs_base)}; median "
              f"**{np.median(vs_base):.2f}×** (in CPU time per event: "
              f"{', '.join(f'{r:.2f}×' for r in cpu_vs_base)}; median **{np.median(cpu_vs_base):.2f}×**); "
              f"new default / the faster per-event full update: "
              f"{', '.join(f'{r:.0f}×' for r in vs_slow)}; median **{np.median(vs_slow):.0f}×** "
              f"(load {os.getloadavg()[0]:.2f})\n")

    if "mean_field" in only:
        mf = bench_mean_field(2_000_000 if q else 20_000_000)
        print("## Mean field (L = 1024)\n\n| event table | events/s |\n| --- | ---: |")
        for table, r in mf:
            print(f"| {'none' if table == 0 else f'every {table}th'} | {r:.3g} |")

    if "scaling" in only:
        sizes = ([int(x) for x in args.sizes.split(",")] if args.sizes else
                 (64, 128, 256, 1024) if q else (64, 128, 256, 512, 1024, 2048, 4096))
        rows = bench_scaling(sizes, reps)
        print("\n## Cost per event against L: baseline and new default, interleaved in one run\n")
        print(scaling_table(rows))
        setups = ", ".join(f"{r['L']}: {r['setup']:.2f} s" for r in rows)
        print(f"\nsetup (table + FFT plan), median per L: {setups}")

    if "flush" in only:
        fl = bench_flush(1024)
        print("\n## One flush at L = 1024 (2 forward + 2 inverse real FFTs, kernel product, field add)\n")
        print("| backend | threads | precision | ms |\n| --- | ---: | --- | ---: |")
        for b, t, d, s_ in fl:
            print(f"| {b} | {t} | {d} | {1e3 * s_:.2f} |")

    if "precision" in only:
        pr = bench_precision(256, 20_000 if q else 100_000)
        print(f"\n## float32 against float64 (L = 256, {pr['n']} events, same seed)\n")
        print(f"- events/s: float64 {pr['r64']:.3g}, float32 {pr['r32']:.3g} (ratio {pr['r32'] / pr['r64']:.2f})")
        print(f"- identical orientations for the first {pr['first_divergence']} events; up to there the "
              f"largest local-stress difference is {pr['max_local_err']:.2e} (local stress sd {pr['local_scale']:.3g})")
        print(f"- field after the same {pr['n']} events: max relative error {pr['field_rel_err']:.2e}")

    print(f"\nload average after the timings: {os.getloadavg()[0]:.2f}")
    if "memory" in only:
        base = baseline_rss()
        print(f"\n## Peak resident size (fresh process; imports alone {base / 1024:.0f} MiB)\n")
        print("| run | L | events | peak RSS MiB | wall s |\n| --- | ---: | ---: | ---: | ---: |")
        mem = [("mean field", "mf", 4096, 1_000_000, 0), ("mean field", "mf", 4096, 10_000_000, 0),
               ("mean field, table every 1000th", "mf", 4096, 10_000_000, 1000),
               ("interactions", "el", 1024, 20_000, 0)]
        if not q:
            mem.append(("interactions", "el", 4096, 40_000, 0))
        for name, kind, L_, n, table in mem:
            m = peak_rss(kind, L_, n, table)
            print(f"| {name} | {L_} | {n} | {m['maxrss_kB'] / 1024:.0f} | {m['wall']:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
