"""Soak test of checkpoints (not CI): a long lattice run killed (SIGKILL) at random moments and resumed
from its checkpoint each time must end with the very Dataset of the uninterrupted run.

    .venv/bin/python -m benchmarks.bench_soak [--events 100000000] [--kills 5] [--L 64] [--model elastic_interactions]

Both runs go through the CLI a user types (``mesofoam lattice SCENE --out X --checkpoint C``), each in its
own process. Prints the kill times, the resumes, the wall times and the verdict.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENE = """
[lattice]
L = {L}
n_events = {n}
sigma = 0.05
seed = 11
series_points = 2000
event_table_every = {every}
effects = ["coarsening_events", "stress_bias", "{model}"]
[lattice.material]
G = 0.42
c = 1.25
lambda_mean = 0.3
chi = 8.3
sigma_y = 0.15
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=100_000_000)
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--L", type=int, default=64)
    ap.add_argument("--model", default="elastic_interactions")
    ap.add_argument("--seed", type=int, default=1, help="of the kill moments")
    args = ap.parse_args(argv)
    import numpy as np
    import xarray as xr

    d = Path(tempfile.mkdtemp(prefix="mesofoam-soak-"))
    scene = d / "soak.toml"
    scene.write_text(SCENE.format(L=args.L, n=args.events, every=max(1, args.events // 100_000), model=args.model))
    cli = [sys.executable, "-m", "mesofoam", "lattice", str(scene), "--no-progress"]
    print(f"soak: {args.events:.3g} events, L = {args.L}, {args.model}; load {os.getloadavg()[0]:.2f}", flush=True)
    t0 = time.perf_counter()
    subprocess.run(cli + ["--out", str(d / "plain.nc")], check=True, capture_output=True)
    plain_wall = time.perf_counter() - t0
    print(f"soak: uninterrupted run {plain_wall:.0f} s", flush=True)
    rng = np.random.default_rng(args.seed)
    kills = np.sort(rng.uniform(0.05, 0.95, args.kills)) * plain_wall
    ck, out = d / "run.ck", d / "killed.nc"
    run = cli + ["--out", str(out), "--checkpoint", str(ck), "--checkpoint-seconds", str(max(1.0, plain_wall / 50))]
    t0, elapsed = time.perf_counter(), 0.0
    for k, when in enumerate(kills):
        p = subprocess.Popen(run, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(max(0.0, when - elapsed))
        p.send_signal(signal.SIGKILL)
        p.wait()
        elapsed = when
        print(f"soak: kill {k + 1} at {when:.0f} s of work ({_saved(ck)})", flush=True)
    subprocess.run(run, check=True, capture_output=True)
    a = xr.open_dataset(d / "plain.nc").load().drop_attrs()
    b = xr.open_dataset(out).load().drop_attrs()
    same = a.identical(b)
    print(f"soak: killed {args.kills} times and resumed, total {time.perf_counter() - t0:.0f} s: "
          f"{'IDENTICAL to the uninterrupted run' if same else 'DIFFERENT from the uninterrupted run'}")
    return 0 if same else 1


def _saved(ck: Path) -> str:
    """What the checkpoint holds, from its header (JSON in the zip: data, no pickle)."""
    import json
    import zipfile

    if not ck.exists():
        return "no checkpoint yet"
    with zipfile.ZipFile(ck) as zf:
        return f"checkpoint at {json.loads(zf.read('header.json'))['count']:,} events"


if __name__ == "__main__":
    sys.exit(main())
