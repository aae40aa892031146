"""``python -m benchmarks`` (``make bench``): the quick benchmarks of both scales, one after the other.

Each prints its own table (speeds side by side with their baselines, as ratios, in one run). The full
measurements of docs/benchmarks.md take longer: run each module with its own options, e.g.
``python -m benchmarks.bench_creep --sizes 400,1600 --t1-events 30``.
"""
from __future__ import annotations

import importlib
import os
import sys
import time

QUICK = [  # (module, arguments): a few minutes in all on 2 cores
    ("benchmarks.bench_startup", ["--repeat", "3"]),
    ("benchmarks.bench_lattice", ["--quick"]),
    ("benchmarks.bench_creep", ["--sizes", "100,200", "--t1-events", "10"]),
    ("benchmarks.bench_foam", ["--sizes", "100,400"]),
    ("benchmarks.bench_diffusion", []),
    ("benchmarks.bench_draw", ["--raw", "--frames", "60"]),
]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        for mod, args in QUICK:
            print(f"  {mod} {' '.join(args)}")
        return 0
    load = os.getloadavg()[0]
    print(f"mesofoam quick benchmarks, {time.strftime('%Y-%m-%d %H:%M')}, load average {load:.2f} "
          f"({os.cpu_count()} cores)\n", flush=True)
    status = 0
    for mod, args in QUICK:
        print(f"== {mod} {' '.join(args)}", flush=True)
        t0 = time.perf_counter()
        rc = importlib.import_module(mod).main(args)
        status = status or int(rc or 0)
        print(f"   [{time.perf_counter() - t0:.0f} s]\n", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
